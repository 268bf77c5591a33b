"""Contact laws: the normal force of a surface at a depth and its rate (a registry).

A contact law maps the depth δ of the tool point behind a plane (m, > 0 in
contact), its rate δ̇ = −n·v (m/s) and the law's inner state s to the normal
force f (N, along the outward normal n; the wall only pushes, so f ≤ 0 is no
force) and ṡ. Every surface applies it on its tangent plane under the tool: a
plane wall on itself, a cylinder or a step on the plane that touches it there
(:mod:`.surfaces`), so one law works on every shape. The laws are the entries of
:data:`~hybrid_impedance.registry.CONTACT_LAWS` (``wall: {model: plane, law:
{law: <name>, ...}}``, or ``law: {law: <name>, ...}`` of a surface); the built-in
ones, the paper's Mills–Lockhorst law (eq 8–9) and the spring-damper
(Kelvin–Voigt) one, are compiled (:func:`~hybrid_impedance.kernels.plant.wall_force`):
their sections are these frozen dataclasses, used by the schema as they are (as
:class:`~hybrid_impedance.control.estimators.AccelerationSpec` is), and each
hands the plane walls their compiled form (:meth:`ContactLaw.plane_wall`). A
plug-in law is written in Python: a plant calls it from every integrator stage
(the same loop, slower), and MuJoCo, whose contact is a spring-damper, refuses
it with the law's :attr:`ContactLaw.mujoco_refusal`; a plug-in law that is a
spring-damper hands over a :class:`~.environments.KelvinVoigtWall` from
:meth:`ContactLaw.plane_wall` and then runs compiled, and on MuJoCo, as the
built-in one does.

The law sees only the depth and its rate along the normal (the surface gives the
normal and the plane); it has no tangential force: a frictionless contact, as
our plant's walls are (Coulomb friction is MuJoCo's, ``friction`` of kelvin_voigt).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .. import registry
from ..errors import ParameterError
from .environments import (
    NO_FORCE,
    Environment,
    KelvinVoigtWall,
    MillsLockhorstWall,
    compiled_force,
    unit_vector,
)

__all__ = ["KELVIN_VOIGT_ENTRY", "MILLS_LOCKHORST_ENTRY", "ContactLaw", "KelvinVoigtLaw",
           "LawWall", "MillsLockhorstLaw", "law_force"]


class ContactLaw(ABC):
    """The normal force of a contact at depth δ and rate δ̇, with an inner state.

    Attributes:
        n_states: size of the inner state s (integrated with the plant's state).
        uses_velocity: False when f does not depend on δ̇ (the plant then saves
            computing the tool's velocity in every stage; δ̇ is passed as 0).
        mujoco_refusal: why MuJoCo cannot run this law (its contact is a
            spring-damper): the one line a MuJoCo case with it is refused with.
    """

    n_states: int = 0
    uses_velocity: ClassVar[bool] = True
    mujoco_refusal: ClassVar[str] = ("MuJoCo's contact is a spring-damper, f = K d + B ḋ "
                                     "(law: kelvin_voigt)")

    def initial_state(self) -> np.ndarray:
        """Inner state at the start of a run, (n_states,)."""
        return np.zeros(self.n_states)

    @abstractmethod
    def normal_force(self, depth: float, rate: float,
                     s: np.ndarray) -> tuple[float, np.ndarray]:
        """The normal force and the inner state's rate.

        Args:
            depth: δ, m, the tool point's depth behind the tangent plane (≤ 0:
                not touching; the law is called then too, so its state may relax).
            rate: δ̇ = −n·v, m/s (0 if ``uses_velocity`` is False).
            s: (n_states,) inner state.

        Returns:
            (f, N, along the outward normal; a value ≤ 0 is no force.
            ds/dt, (n_states,)).
        """

    def plane_wall(self, point: np.ndarray, normal: np.ndarray) -> Environment | None:
        """The compiled plane wall of this law at ``point``, ``normal`` (None: a Python law)."""
        return None


def law_force(law: ContactLaw, n: np.ndarray, offset: float, p_world: np.ndarray,
              v_world: np.ndarray | None, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """F (3,), N, and ṡ of ``law`` on the plane {x: n·x = offset} (n outward, unit).

    δ = offset − n·p and δ̇ = −n·v, summed in the order of
    :func:`~hybrid_impedance.kernels.plant.wall_force`, so that a law computing
    the same f as a compiled one gives the same force to the last bit. The
    shared ``NO_FORCE`` when f ≤ 0 (unilateral).
    """
    p = p_world
    depth = offset - (n[0] * p[0] + n[1] * p[1] + n[2] * p[2])
    rate = 0.0 if v_world is None else -(n[0] * v_world[0] + n[1] * v_world[1]
                                         + n[2] * v_world[2])
    f, ds = law.normal_force(float(depth), float(rate), np.asarray(s, dtype=float))
    ds = np.asarray(ds, dtype=float)
    if not f > 0.0:
        return NO_FORCE, ds
    return np.array([f * n[0], f * n[1], f * n[2]]), ds


class LawWall(Environment):
    """A plane wall of a contact law written in Python (a plug-in's).

    Args:
        point: (3,) a point of the plane, world, m.
        normal: (3,) outward normal (normalized).
        law: the contact law.
    """

    def __init__(self, point: np.ndarray, normal: np.ndarray, law: ContactLaw):
        self.point = np.asarray(point, dtype=float)
        self.normal = unit_vector(normal)
        self.law = law
        self.n_states = law.n_states
        self.uses_velocity = law.uses_velocity  # type: ignore[misc]

    def initial_state(self) -> np.ndarray:
        """The law's initial inner state."""
        return np.asarray(self.law.initial_state(), dtype=float)

    def penetration(self, p_world: np.ndarray) -> float:
        """Signed depth of p behind the plane, m (negative in free space)."""
        return float(self.normal @ self.point) - float(self.normal @ p_world)

    def force_and_rate(self, p_world, v_world, s):
        """The law's normal force along the plane's normal."""
        return law_force(self.law, self.normal, float(self.normal @ self.point), p_world,
                         v_world, s)


def _positive(obj: object, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not np.isfinite(v) or not v > 0:
            raise ParameterError(name, f"must be a positive number, got {v!r}")


def _compiled_normal_force(wall: Environment, depth: float, rate: float,
                           s: np.ndarray) -> tuple[float, np.ndarray]:
    """F and ṡ of a compiled plane wall whose normal is +z through the origin."""
    F, ds = compiled_force(wall.kernel_params(), np.array([0.0, 0.0, -depth]),  # type: ignore[arg-type]
                           np.array([0.0, 0.0, -rate]), s, wall.n_states)
    return float(F[2]), ds


_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class MillsLockhorstLaw(ContactLaw):
    """The paper's law (eq 8–9): K_e1 in parallel with K_e2 in series with B_e.

    f = (K_e1 + K_e2) δ − K_e2 x_i, ẋ_i = (K_e2 / B_e)(δ − x_i) in contact; out of
    contact x_i relaxes, ẋ_i = −(K_e2 / B_e) x_i (:class:`~.environments.MillsLockhorstWall`).

    Attributes:
        Ke1, Ke2: stiffnesses, N/m.
        Be: damping, N·s/m.
        law: ``mills_lockhorst``.
    """

    Ke1: float
    Ke2: float
    Be: float
    law: Literal["mills_lockhorst"] = "mills_lockhorst"
    #: read by the schema (pydantic) when it validates this section: unknown keys are errors
    __pydantic_config__: ClassVar[dict[str, str]] = {"extra": "forbid"}
    n_states: ClassVar[int] = 1  # type: ignore[misc]
    uses_velocity: ClassVar[bool] = False

    def __post_init__(self):
        _positive(self, "Ke1", "Ke2", "Be")

    def plane_wall(self, point: np.ndarray, normal: np.ndarray) -> MillsLockhorstWall:
        """The compiled Mills–Lockhorst wall."""
        return MillsLockhorstWall(np.asarray(point, dtype=float), np.asarray(normal, dtype=float),
                                  float(self.Ke1), float(self.Ke2), float(self.Be))

    def normal_force(self, depth, rate, s):
        """Eq 8–9, by the compiled wall's kernel."""
        return _compiled_normal_force(self.plane_wall(np.zeros(3), _Z), depth, rate, s)


@dataclass(frozen=True)
class KelvinVoigtLaw(ContactLaw):
    """A spring-damper: f = K d + B ḋ with d = δ + offset (MuJoCo's native contact).

    Attributes:
        K: stiffness, N/m.
        B: damping, N·s/m (≥ 0).
        contact_offset: contact starts this far in front of the surface, m (≥ 0).
        friction: Coulomb μ along the surface (MuJoCo only; our plant refuses μ > 0).
        law: ``kelvin_voigt``.
    """

    K: float
    B: float = 0.0
    contact_offset: float = 0.0
    friction: float = 0.0
    law: Literal["kelvin_voigt"] = "kelvin_voigt"
    __pydantic_config__: ClassVar[dict[str, str]] = {"extra": "forbid"}  # as above

    def __post_init__(self):
        _positive(self, "K")
        for name in ("B", "contact_offset", "friction"):
            v = getattr(self, name)
            if isinstance(v, bool) or not np.isfinite(v) or not v >= 0:
                raise ParameterError(name, f"must be >= 0, got {v!r}")

    def plane_wall(self, point: np.ndarray, normal: np.ndarray) -> KelvinVoigtWall:
        """The compiled spring-damper wall."""
        return KelvinVoigtWall(np.asarray(point, dtype=float), np.asarray(normal, dtype=float),
                               float(self.K), float(self.B), float(self.contact_offset),
                               float(self.friction))

    def normal_force(self, depth, rate, s):
        """F = K d + B ḋ, by the compiled wall's kernel."""
        return _compiled_normal_force(self.plane_wall(np.zeros(3), _Z), depth, rate, s)


def _itself(spec: ContactLaw, ctx: registry.ContactLawContext) -> ContactLaw:
    """A built-in law's section is the law."""
    return spec


# the package's entry points (group hybrid_impedance.contact_laws), registered from
# hybrid_impedance.entry_points as a plug-in's ENTRY is
MILLS_LOCKHORST_ENTRY = registry.Entry("mills_lockhorst", MillsLockhorstLaw, _itself)
KELVIN_VOIGT_ENTRY = registry.Entry("kelvin_voigt", KelvinVoigtLaw, _itself)
