"""``inclined``: the surface tilted about normal × slide, receding along the slide."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

from ....errors import ConfigError
from ....registry import Entry
from ....schema.base import Finite
from ....schema.config import merge
from .base import ArmFacts, ScenarioSpec, Variant, plane_wall, vec

__all__ = ["ENTRY", "inclined", "InclinedScenario", "tilted_normal"]


class InclinedScenario(ScenarioSpec):
    """The wall tilted by ``angle_deg`` through the start point; the controller keeps its frame.

    Changes the wall's ``point`` (the start point) and ``normal``: the plane is
    turned by θ about the axis a = n × s (n the original outward normal, s the
    slide direction) through the start point, so the new normal is
    n' = n cos θ + s sin θ. With θ > 0 the surface recedes along the slide: a
    point p_start + x s lies x sin θ in front of the new plane, so a tool that
    follows the reference along s loses the surface unless its force loop
    follows it (θ < 0: the surface rises into the path). The task frame (force
    axis along the original n) is pinned to the arm config's: the controller
    does not know the tilt. This is the test of an uncertain constraint-surface
    orientation (an "unknown constraint": Yoshikawa & Sudou 1993, who estimate
    it on line), here as a tilt neither the reference nor the frame follows.

    Attributes:
        angle_deg: θ, degrees (|θ| < 90).
    """

    name: Literal["inclined"] = "inclined"
    angle_deg: Finite = 15.0
    summary: ClassVar[str] = "the wall tilted 15 deg about normal x slide, receding along the slide"


def tilted_normal(normal: np.ndarray, slide: np.ndarray, angle: float) -> np.ndarray:
    """The normal n turned by ``angle`` (rad) about n × s: n cos θ + s sin θ (unit)."""
    n = np.cos(angle) * normal + np.sin(angle) * slide
    return n / np.linalg.norm(n)


def inclined(spec: InclinedScenario, arm: ArmFacts) -> list[Variant]:
    """One variant: the plane through the start point with the tilted normal."""
    plane_wall(arm, spec.name)
    if not abs(spec.angle_deg) < 90.0:
        raise ConfigError("angle_deg", f"scenario 'inclined' needs |angle_deg| < 90, got "
                          f"{spec.angle_deg:g}")
    n = tilted_normal(arm.normal, arm.slide, np.radians(spec.angle_deg))
    over = {"wall": {"point": vec(arm.p_start), "normal": vec(n)}}
    return [Variant("", merge(over, arm.frame()), {"angle_deg": float(spec.angle_deg)})]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> inclined(spec, ctx.arm)
ENTRY = Entry("inclined", InclinedScenario, lambda spec, ctx: inclined(spec, ctx.arm))
