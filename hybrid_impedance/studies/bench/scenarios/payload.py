"""``payload``: an unmodelled mass attached at the tool half-way through the run."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ....registry import Entry
from ....schema.base import PosFloat
from .base import ArmFacts, ScenarioSpec, Variant

__all__ = ["ENTRY", "payload", "PayloadScenario"]


class PayloadScenario(ScenarioSpec):
    """A point payload of ``fraction`` × the arm's moving mass picked up at the tool mid-run.

    Changes the plant only: ``payload: {mass: fraction × arm.moving_mass, at:
    duration / 2}`` (the case's ``payload`` section: at ``at`` s the true
    arm's tool body gains ``mass`` kg at the tool frame's origin, ``com`` and
    ``inertia`` left at the section's defaults); the controller's model does
    not change. A step change of the inertial parameters the controller does
    not know: the "unknown payload" test of adaptive and learning control
    (Slotine & Li 1987; Craig, Hsu & Sastry 1987), here during a contact task.

    Attributes:
        fraction: the payload's mass as a share of ``arm.moving_mass`` (every
            body a joint moves).
    """

    name: Literal["payload"] = "payload"
    fraction: Annotated[PosFloat, Field(le=10)] = 0.1
    summary: ClassVar[str] = "an unmodelled payload of 10 % of the moving mass at the tool, mid-run"


def payload(spec: PayloadScenario, arm: ArmFacts) -> list[Variant]:
    """One variant: the ``payload`` section's mass and time."""
    m, t = float(spec.fraction) * arm.moving_mass, 0.5 * float(arm.duration)
    return [Variant("", {"payload": {"mass": m, "at": t}}, {"mass": m, "at": t})]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> payload(spec, ctx.arm)
ENTRY = Entry("payload", PayloadScenario, lambda spec, ctx: payload(spec, ctx.arm))
