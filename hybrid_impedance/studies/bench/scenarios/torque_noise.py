"""``torque_noise``: white noise on every joint's applied torque."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ....registry import Entry
from ....schema.base import PosFloat
from .base import ArmFacts, ScenarioSpec, Variant

__all__ = ["ENTRY", "torque_noise", "TorqueNoiseScenario"]


class TorqueNoiseScenario(ScenarioSpec):
    """The arm config's task with white noise of σ N·m on every joint's applied torque.

    One variant per σ in ``values``: ``plant.actuation.noise: σ``, a normal draw
    per joint and control sample, held over the period, added to the torque the
    actuators apply (the controller's command is what it was; the controller is
    not told). Seeded by the case's ``seed`` through the actuators' own stream
    (``default_rng([seed, 26])``), independent of the sensors' and the network's,
    so the benchmark's seeds are independent realisations. Nothing else changes.

    Why: motor drives apply their command with current ripple and quantised PWM;
    a compensator that learns or identifies from the applied torque's effect
    (the network's ε, the observers' residuals, time-delay estimation's
    τ(t − L)) sees an unmodelled random disturbance. 0.5 N·m is about 1 % of the
    paper arm's gravity torques and of a Panda's small-joint limit (12 N·m), the
    order of a drive's torque ripple (docs/beyond.md, "Actuators").

    Attributes:
        values: the σ, N·m, > 0 (one variant each; label ``f"{σ:g}"``).
    """

    name: Literal["torque_noise"] = "torque_noise"
    values: Annotated[list[PosFloat], Field(min_length=1)] = [0.5]
    summary: ClassVar[str] = "white noise of sigma 0.5 N·m on every joint's applied torque"


def torque_noise(spec: TorqueNoiseScenario, arm: ArmFacts) -> list[Variant]:
    """One variant per σ: the actuators' noise."""
    return [Variant(f"{float(s):g}", {"plant": {"actuation": {"noise": float(s)}}},
                    {"torque_noise": float(s)}) for s in spec.values]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> torque_noise(spec, ctx.arm)
ENTRY = Entry("torque_noise", TorqueNoiseScenario, lambda spec, ctx: torque_noise(spec, ctx.arm))
