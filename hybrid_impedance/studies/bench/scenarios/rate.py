"""``rate``: the same task at other control rates than the arm config's."""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ....registry import Entry
from ....schema.base import PosFloat
from .base import ArmFacts, ScenarioSpec, Variant

__all__ = ["divisor_step", "ENTRY", "rate", "RateScenario"]


class RateScenario(ScenarioSpec):
    """The arm config's task with the controller sampled at other rates (500 Hz and 2 kHz).

    One variant per rate f in ``values``: ``simulation.control_period: 1/f``. The
    plant's physics stays the arm config's: our plant keeps its integration step
    h where it divides the new period, else takes the largest step below h that
    does (period / ceil(period / h)); MuJoCo keeps its timestep where it divides
    the period, else the same rule. References, gains and the wall are the arm
    config's, sampled on the new grid. Whatever a compensator does per sample
    (a learning rate, an observer's discrete gain, a difference quotient) now
    acts at the new rate: that, and the zero-order hold's half-period lag
    (1 ms at 500 Hz), is what the scenario measures.

    Why: 1 kHz is the paper's rate and a Franka's; UR arms run 500 Hz, many
    research torque loops 2-4 kHz. A compensator whose verdict only holds at
    1 kHz is tuned to the period, not to the arm.

    Attributes:
        values: the control rates, Hz (one variant each; label ``f"{f:g}"``).
    """

    name: Literal["rate"] = "rate"
    values: Annotated[list[PosFloat], Field(min_length=1)] = [500.0, 2000.0]
    summary: ClassVar[str] = "control rate 500 Hz and 2 kHz instead of the arm config's"


def divisor_step(period: float, h: float) -> float:
    """The largest step ≤ h (s) that divides ``period`` (s) into whole steps."""
    ratio = period / h
    if abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio) and round(ratio) >= 1:
        return h
    return period / math.ceil(ratio - 1e-9)


def rate(spec: RateScenario, arm: ArmFacts) -> list[Variant]:
    """One variant per rate: the control period, and the steps the plant then needs."""
    sim = arm.case.simulation
    h = float(sim.control_period) / sim.substeps
    out = []
    for f in spec.values:
        period = 1.0 / float(f)
        over: dict = {"simulation": {"control_period": period,
                                     "integration_step": divisor_step(period, h)}}
        mj = getattr(arm.case.plant, "mujoco", None)
        if arm.engine == "mujoco" and mj is not None:
            step = divisor_step(period, float(mj.timestep))
            if step != float(mj.timestep):
                over["plant"] = {"mujoco": {"timestep": step}}
        out.append(Variant(f"{float(f):g}", over, {"rate": float(f), "control_period": period}))
    return out


#: the registry entry: factory(spec, ctx: ScenarioContext) -> rate(spec, ctx.arm)
ENTRY = Entry("rate", RateScenario, lambda spec, ctx: rate(spec, ctx.arm))
