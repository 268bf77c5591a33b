"""``friction``: Coulomb friction along the surface (MuJoCo's contact)."""

from __future__ import annotations

from typing import ClassVar, Literal

from ....registry import Entry
from ....schema.base import NonNegFloat
from .base import ArmFacts, ScenarioSpec, Variant, plane_wall

__all__ = ["ENTRY", "friction", "FrictionScenario", "MUJOCO"]


#: MuJoCo's settings of configs/paper_friction.yaml (docs/engines.md): 4 RK4 steps per 1 ms.
MUJOCO = {"timestep": 0.00025, "integrator": "rk4", "tool_radius": 0.005}


class FrictionScenario(ScenarioSpec):
    """Coulomb friction μ between the tool and the wall, which the paper assumes away.

    Changes the engine to MuJoCo (the only one that models surface friction:
    ``plant.engine: mujoco`` with configs/paper_friction.yaml's options,
    timestep 0.25 ms, RK4, a 5 mm tool sphere) and the wall to its spring-damper
    contact, ``model: kelvin_voigt`` with ``friction: mu``: a Mills–Lockhorst
    wall becomes K = Ke1, B = Be (at rest the Mills–Lockhorst wall's stiffness
    is Ke1, so the two agree statically and differ in transients:
    docs/engines.md; paper_friction.yaml does the same for the paper's wall);
    a Kelvin–Voigt wall keeps its K, B and contact offset. Geometry,
    references and gains are the arm config's. The drag μ f_n along the slide
    is a disturbance on the motion axes and couples them with the normal
    force: the "contact friction" test of force control (friction
    compensation in constrained motion; the paper's frictionless-wall
    assumption, Section 5, is what it removes).

    Its control variant ``mu0`` is the same run with μ = 0: the same engine,
    contact law, wall and step, so the difference between the two variants
    is friction's alone (against the ``paper`` scenario a compensator's
    result also moves with the engine and the contact law). The variant
    ``mu<μ>`` (``mu0.3``) is the friction run.

    Attributes:
        mu: the Coulomb coefficient along the surface.
        control: also run the μ = 0 control variant.
    """

    name: Literal["friction"] = "friction"
    mu: NonNegFloat = 0.3
    control: bool = True
    engine: ClassVar[str | None] = "mujoco"
    engine_reason: ClassVar[str] = "surface friction"
    summary: ClassVar[str] = ("Coulomb friction mu = 0.3 along the wall and its mu = 0 control "
                              "(MuJoCo, spring-damper wall)")


def friction(spec: FrictionScenario, arm: ArmFacts) -> list[Variant]:
    """The μ = 0 control (``control``) and the μ run: MuJoCo, the wall's spring-damper."""
    wall = plane_wall(arm, spec.name)
    if wall["model"] == "mills_lockhorst":
        law = {"K": wall["Ke1"], "B": wall["Be"], "contact_offset": 0.0}
    else:
        law = {"K": wall["K"], "B": wall["B"], "contact_offset": wall["contact_offset"]}
    mus = ([0.0] if spec.control and spec.mu > 0 else []) + [float(spec.mu)]
    out = []
    for mu in mus:
        section = {"model": "kelvin_voigt", "point": wall["point"], "normal": wall["normal"],
                   "tangent": wall["tangent"], **law, "friction": mu}
        over = {"wall": section, "plant": {"engine": "mujoco", "mujoco": dict(MUJOCO)}}
        out.append(Variant(f"mu{mu:g}", over, {"mu": mu}))
    return out


#: the registry entry: factory(spec, ctx: ScenarioContext) -> friction(spec, ctx.arm)
ENTRY = Entry("friction", FrictionScenario, lambda spec, ctx: friction(spec, ctx.arm))
