"""``actuator``: joint torque loops of finite bandwidth (a first-order lag on the torque)."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ....registry import Entry
from ....schema.base import PosFloat
from .base import ArmFacts, ScenarioSpec, Variant

__all__ = ["actuator", "ActuatorScenario", "ENTRY"]


class ActuatorScenario(ScenarioSpec):
    """The arm config's task with actuators that follow the command through a first-order lag.

    One variant per cut-off f_c in ``values``: ``plant.actuation.bandwidth: f_c``,
    the applied torque a first-order lag of the command with time constant
    T = 1 / (2π f_c) (0.80 ms at 200 Hz, 3.2 ms at 50 Hz, 8.0 ms at 20 Hz), exact
    over each integration step, starting at steady state on the first command.
    The controller is not told. Nothing else changes (sensors, gains, references).

    Why: a torque-controlled joint closes a current loop and often a joint torque
    loop whose bandwidth is finite; a first-order lag at f_c is the simplest
    honest model (docs/beyond.md, "Actuators", cites the values). 200 Hz is a
    fast torque loop, 50 Hz and 20 Hz are what compliant or series-elastic
    joints and heavily filtered torque references give. The robustness envelope
    reads the lowest f_c at which a compensator completes every seed.

    Attributes:
        values: the cut-off frequencies, Hz, each below the Nyquist frequency of the
            arm's control period (one variant each; label ``f"{f_c:g}"``).
    """

    name: Literal["actuator"] = "actuator"
    values: Annotated[list[PosFloat], Field(min_length=1)] = [200.0, 50.0, 20.0]
    summary: ClassVar[str] = ("first-order torque lag at 200, 50 and 20 Hz, unknown to "
                              "the controller")

def actuator(spec: ActuatorScenario, arm: ArmFacts) -> list[Variant]:
    """One variant per cut-off: the actuators' bandwidth."""
    return [Variant(f"{float(f):g}", {"plant": {"actuation": {"bandwidth": float(f)}}},
                    {"bandwidth": float(f)}) for f in spec.values]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> actuator(spec, ctx.arm)
ENTRY = Entry("actuator", ActuatorScenario, lambda spec, ctx: actuator(spec, ctx.arm))
