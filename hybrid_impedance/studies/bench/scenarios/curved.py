"""``curved``: a convex cylinder whose normal turns along the slide."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field

from ....registry import Entry
from ....schema.base import PosFloat
from ....schema.config import merge
from .base import ArmFacts, ScenarioSpec, Variant, law_keys, plane_wall, vec

__all__ = ["curved", "CurvedScenario", "ENTRY", "HOLD_RADIUS", "radius"]


#: m, the cylinder's radius (times ``arm.scale``) on an arm whose reference does not slide.
HOLD_RADIUS = 0.5


class CurvedScenario(ScenarioSpec):
    """The plane replaced by a convex cylinder tangent to it at the start point.

    Changes the wall to ``model: cylinder`` with the arm wall's contact law:
    its surface passes through the start point with the original outward
    normal n there, its axis is a = n × s (s the slide direction) through
    p_start − R n, so along the slide the surface falls away and its normal
    turns towards s. R = L / sin(turn) for a slide of length L: the surface
    point whose coordinate along s is L (where a force loop pressing along n
    finds the surface at the end of the slide) has a normal turned by
    ``turn_deg``. On an arm whose reference does not slide, R = 0.5 m ×
    ``arm.scale`` (:data:`HOLD_RADIUS`). The task frame is pinned to the arm
    config's (a cylinder gives none). This is contour following of an unknown
    curved surface with a fixed task frame (the "unknown contour" test of
    contour following; Villani & De Schutter, "Force control", Springer
    Handbook of Robotics).

    Attributes:
        turn_deg: degrees the normal turns over the slide (0 < turn < 90).
    """

    name: Literal["curved"] = "curved"
    turn_deg: Annotated[PosFloat, Field(lt=90)] = 20.0
    summary: ClassVar[str] = "a convex cylinder: the normal turns 20 deg over the slide"


def radius(spec: CurvedScenario, arm: ArmFacts) -> float:
    """R, m: slide_length / sin(turn), or the documented default without a slide."""
    if arm.slide_length > 1e-9:
        return arm.slide_length / float(np.sin(np.radians(spec.turn_deg)))
    return HOLD_RADIUS * arm.scale


def curved(spec: CurvedScenario, arm: ArmFacts) -> list[Variant]:
    """One variant: the cylinder section (replacing the plane) and the pinned frame."""
    wall = plane_wall(arm, spec.name)
    R = radius(spec, arm)
    axis = np.cross(arm.normal, arm.slide)
    over = {"wall": {"model": "cylinder", "point": vec(arm.p_start - R * arm.normal),
                     "axis": vec(axis / np.linalg.norm(axis)), "radius": R, "concave": False,
                     **law_keys(wall)}}
    return [Variant("", merge(over, arm.frame()),
                    {"radius": R, "turn_deg": float(spec.turn_deg)})]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> curved(spec, ctx.arm)
ENTRY = Entry("curved", CurvedScenario, lambda spec, ctx: curved(spec, ctx.arm))
