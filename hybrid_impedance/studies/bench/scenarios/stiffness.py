"""``stiffness``: the task on walls of other stiffnesses than the one the arm config names."""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ....registry import Entry
from ....schema.base import PosFloat
from .base import ArmFacts, ScenarioSpec, Variant, plane_wall

__all__ = ["ENTRY", "integration_step", "stiffness", "StiffnessScenario"]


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

    The plant's integration step follows the wall, the gains do not: on our
    plant the Mills–Lockhorst internal state relaxes at λ = K_e2 / B_e (eq 9),
    1e4 s⁻¹ at 1e6 N/m with the paper's B_e = 100 N·s/m, which explicit RK4 at
    1 ms cannot follow (hλ = 10: the run ends ``non_finite``). A variant whose
    λ h exceeds 1 sets ``simulation.integration_step`` to the control period
    divided by ceil(λ · control_period) (1e-4 s at 1e6 N/m on the paper's arm).

    A value equal to the arm config's own stiffness (1e4 N/m on every shipped
    arm) is left out: that run is the ``paper`` scenario's, and a second copy
    of it would be a repeated column of the leaderboard.

    Attributes:
        values: the stiffnesses, N/m (one variant each; label ``f"{K:.0e}"``).
    """

    name: Literal["stiffness"] = "stiffness"
    values: Annotated[list[PosFloat], Field(min_length=1)] = [1e3, 1e5, 1e6]
    summary: ClassVar[str] = "wall stiffness 1e3 to 1e6 N/m, unknown to the controller"


def integration_step(arm: ArmFacts, Ke2: float, Be: float) -> float | None:
    """The step our plant needs for a Mills–Lockhorst wall state (λ h ≤ 1); None: the case's."""
    sim = arm.case.simulation
    dt = float(sim.control_period)
    substeps = math.ceil(dt * Ke2 / Be - 1e-9)
    if arm.engine != "pinocchio" or substeps <= sim.substeps:
        return None
    return dt / substeps


def stiffness(spec: StiffnessScenario, arm: ArmFacts) -> list[Variant]:
    """One variant per stiffness but the arm's own: the wall's law keys, the step it needs."""
    wall = plane_wall(arm, spec.name)
    own = [float(wall[key]) for key in (("Ke1", "Ke2") if wall["model"] == "mills_lockhorst"
                                        else ("K",))]
    out = []
    for k in spec.values:
        k = float(k)
        if all(math.isclose(k, v, rel_tol=1e-12) for v in own):
            continue  # the paper scenario's run (no repeated column)
        over: dict = {"wall": {"Ke1": k, "Ke2": k} if wall["model"] == "mills_lockhorst"
                      else {"K": k}}
        h = integration_step(arm, k, float(wall["Be"])) if wall["model"] == "mills_lockhorst" \
            else None
        if h is not None:
            over["simulation"] = {"integration_step": h}
        out.append(Variant(f"{k:.0e}", over, {"stiffness": k}))
    return out


#: the registry entry: factory(spec, ctx: ScenarioContext) -> stiffness(spec, ctx.arm)
ENTRY = Entry("stiffness", StiffnessScenario, lambda spec, ctx: stiffness(spec, ctx.arm))
