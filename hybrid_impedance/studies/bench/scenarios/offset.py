"""``offset``: the surface farther away than the reference expects: free space, impact, force."""

from __future__ import annotations

from typing import ClassVar, Literal

from ....registry import Entry
from ....schema.base import PosFloat
from ....schema.config import merge
from .base import ArmFacts, ScenarioSpec, Variant, plane_wall, vec

__all__ = ["ENTRY", "offset", "OffsetScenario"]


class OffsetScenario(ScenarioSpec):
    """The wall moved back along −normal by ``distance`` × ``arm.scale``: contact transition.

    Changes the wall's ``point`` only (the plane moved ``distance`` × scale
    behind the start point, its normal unchanged) and lets the tool start off
    the wall (``task.start.on_wall: false``); the references (start pose, slide,
    force ramp) and the task frame are the arm config's, the frame pinned to it.
    The tool starts in free space where the controller believes it is on the
    surface, so the force loop drives it towards the wall, it impacts, and
    then tracks the force: the free-space-to-contact transition, the classic
    impact/contact-transition test of force control (Hogan 1985; Volpe &
    Khosla 1993, "a theoretical and experimental investigation of impact control").

    Attributes:
        distance: m, the wall's distance behind the start point at the paper's
            reach (times ``arm.scale``).
    """

    name: Literal["offset"] = "offset"
    distance: PosFloat = 0.005
    summary: ClassVar[str] = "the wall 5 mm (x scale) behind where the reference expects it"


def offset(spec: OffsetScenario, arm: ArmFacts) -> list[Variant]:
    """One variant: the plane through p_start − d n, the tool starting off it."""
    plane_wall(arm, spec.name)
    d = float(spec.distance) * arm.scale
    over = {"wall": {"point": vec(arm.p_start - d * arm.normal)},
            "task": {"start": {"on_wall": False}}}
    return [Variant("", merge(over, arm.frame()), {"offset": d})]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> offset(spec, ctx.arm)
ENTRY = Entry("offset", OffsetScenario, lambda spec, ctx: offset(spec, ctx.arm))
