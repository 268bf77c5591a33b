"""``stiffness``: the task on walls of other stiffnesses than the one the arm config names."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ...registry import SCENARIOS, Entry
from ...spec.base import PosFloat
from .base import ArmFacts, ScenarioSpec, Variant, plane_wall


class StiffnessScenario(ScenarioSpec):
    """The same task on walls the controller does not know: the contact stiffness swept.

    Changes the wall's stiffness only: ``Ke1 = Ke2 = K`` of a Mills–Lockhorst
    wall (its damping ``Be`` kept), or ``K`` of a Kelvin–Voigt wall (``B``
    kept), one variant per value; geometry, references and gains are the arm
    config's. The hybrid impedance controller's force loop does not use the
    environment's stiffness, so its force tracking and its contact transient
    (impact bounce, chatter) should not depend on it; on a stiff wall the same
    position error is a large force error. In the force-control literature this
    is robustness to environment stiffness (the "unknown/varying environment
    stiffness" test: Seraji & Colbaugh 1997, Jung, Hsia & Bonitz 2004).

    Attributes:
        values: the stiffnesses, N/m (one variant each; label ``f"{K:.0e}"``).
    """

    name: Literal["stiffness"] = "stiffness"
    values: Annotated[list[PosFloat], Field(min_length=1)] = [1e3, 1e4, 1e5, 1e6]
    summary: ClassVar[str] = "wall stiffness 1e3 to 1e6 N/m, unknown to the controller"


def stiffness(spec: StiffnessScenario, arm: ArmFacts) -> list[Variant]:
    """One variant per stiffness (the wall section's law keys only)."""
    wall = plane_wall(arm, spec.name)
    out = []
    for k in spec.values:
        k = float(k)
        law = {"Ke1": k, "Ke2": k} if wall["model"] == "mills_lockhorst" else {"K": k}
        out.append(Variant(f"{k:.0e}", {"wall": law}, {"stiffness": k}))
    return out


ENTRY = SCENARIOS.register(Entry("stiffness", StiffnessScenario, stiffness))
