"""``recontact``: a step down in the surface half-way along the slide."""

from __future__ import annotations

from typing import ClassVar, Literal

from ....errors import ConfigError
from ....registry import Entry
from ....schema.base import PosFloat
from ....schema.config import merge
from .base import ArmFacts, ScenarioSpec, Variant, law_keys, plane_wall, vec

__all__ = ["ENTRY", "recontact", "RecontactScenario"]


class RecontactScenario(ScenarioSpec):
    """A step ``depth`` down at half the slide: contact lost and regained.

    Changes the wall to ``model: stepped`` with the arm wall's contact law: the
    upper plane through the start point with the original normal, ``tangent``
    the slide direction, the step ``at`` half the slide length from the start
    point, beyond which the surface lies ``depth`` further back (2 mm on every
    arm, as the issue says; only ``offset``'s distance scales with the reach).
    The task frame is pinned to the arm config's. The tool, pressing
    while it slides, drops off the edge, flies in free space and must find the
    surface again: loss and re-establishment of contact (the "contact loss /
    re-contact" test; Volpe & Khosla 1993 on the impact that follows).

    Raises ConfigError on an arm whose reference does not slide (no "half the slide").

    Attributes:
        depth: m, the step's height.
    """

    name: Literal["recontact"] = "recontact"
    depth: PosFloat = 0.002
    summary: ClassVar[str] = "a 2 mm step down at half the slide: contact lost and regained"


def recontact(spec: RecontactScenario, arm: ArmFacts) -> list[Variant]:
    """One variant: the stepped section (replacing the plane) and the pinned frame."""
    wall = plane_wall(arm, spec.name)
    if not arm.slide_length > 1e-9:
        raise ConfigError("task.motion", "scenario 'recontact' puts a step half-way along the "
                          "slide; this arm config's reference does not slide")
    depth, at = float(spec.depth), 0.5 * arm.slide_length
    over = {"wall": {"model": "stepped", "point": vec(arm.p_start), "normal": vec(arm.normal),
                     "tangent": vec(arm.slide), "at": at, "depth": depth, **law_keys(wall)}}
    return [Variant("", merge(over, arm.frame()), {"depth": depth, "at": at})]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> recontact(spec, ctx.arm)
ENTRY = Entry("recontact", RecontactScenario, lambda spec, ctx: recontact(spec, ctx.arm))
