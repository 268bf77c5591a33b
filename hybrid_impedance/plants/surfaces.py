"""Surfaces that are not one plane: a cylinder (the normal turns along a slide) and a step.

The contact law is a plane wall's, given as a template: the paper's
Mills–Lockhorst model (eq 8–9, :class:`~.environments.MillsLockhorstWall`) or a
spring-damper (:class:`~.environments.KelvinVoigtWall`), or any
:class:`~.contact.ContactLaw` (a plug-in's, of
:data:`~hybrid_impedance.registry.CONTACT_LAWS`); only the geometry changes. At
every evaluation the surface is replaced by its tangent plane at the point of
the surface nearest to the tool, and that plane's force is the compiled wall's
(:func:`~hybrid_impedance.kernels.plant.wall_force`), or the law's own
(:func:`~.contact.law_force`): one implementation of each contact law for every
shape. The template's own ``point`` and ``normal`` are not used. These
environments are written in Python, so a plant calls them from every integrator
stage (its Python path: the same physics, slower).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from .contact import ContactLaw, law_force
from .environments import (
    Environment,
    KelvinVoigtWall,
    MillsLockhorstWall,
    compiled_force,
    unit_vector,
)

PlaneContact = MillsLockhorstWall | KelvinVoigtWall | ContactLaw
"""A plane wall whose contact law a curved or stepped surface uses, or a contact law."""


class _TangentPlaneSurface(Environment):
    """The contact law of a plane template, on the tangent plane under the tool."""

    contact: PlaneContact

    def _init_contact(self) -> None:
        if not isinstance(self.contact, MillsLockhorstWall | KelvinVoigtWall | ContactLaw):
            raise ParameterError("contact", "must be a MillsLockhorstWall, a "
                                 "KelvinVoigtWall or a ContactLaw, got "
                                 f"{type(self.contact).__name__}")
        self.n_states = self.contact.n_states
        self.uses_velocity = self.contact.uses_velocity  # type: ignore[misc]

    def initial_state(self) -> np.ndarray:
        """The contact law's initial inner state."""
        return np.asarray(self.contact.initial_state(), dtype=float)

    def tangent_plane(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a point of the surface's tangent plane under p, world, m; its outward unit normal)."""
        raise NotImplementedError

    def penetration(self, p_world: np.ndarray) -> float:
        """Signed depth of p behind the surface, m (negative in free space)."""
        point, normal = self.tangent_plane(p_world)
        return float(normal @ (point - np.asarray(p_world, dtype=float)))

    def force_and_rate(self, p_world, v_world, s):
        """The template's contact law on the tangent plane under the tool."""
        point, normal = self.tangent_plane(p_world)
        if isinstance(self.contact, ContactLaw):
            return law_force(self.contact, normal, float(normal @ point), p_world, v_world, s)
        env = np.array(self.contact.kernel_params(), dtype=float)  # a plane wall's: never None
        env[1:4], env[4] = normal, float(normal @ point)
        return compiled_force(env, p_world, v_world, s, self.n_states)


@dataclass
class CylinderWall(_TangentPlaneSurface):
    """A cylinder pressed from outside (convex) or inside (concave).

    The axis passes through ``point`` along ``axis``; r is the tool point's
    distance from the axis and u its radial unit vector. The surface's
    outward normal (towards free space) is u outside the cylinder (convex)
    and −u inside it (concave), and the depth behind the surface is
    δ = R − r (convex) or r − R (concave): as the tool slides around the
    axis, the normal turns with it.

    Attributes:
        point: (3,) a point of the axis, world, m.
        axis: (3,) the axis direction (normalized on init).
        radius: R, m.
        contact: the contact law (a plane wall; its point and normal are unused).
        concave: press on the inside of the cylinder instead of the outside.
    """

    point: np.ndarray
    axis: np.ndarray
    radius: float
    contact: PlaneContact
    concave: bool = False
    n_states: int = field(default=0, init=False)

    def __post_init__(self):
        self.point = np.asarray(self.point, dtype=float)
        self.axis = unit_vector(self.axis, "axis")
        if not self.radius > 0:
            raise ParameterError("radius", f"must be positive, got {self.radius}")
        self._init_contact()

    def tangent_plane(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the nearest surface point, world, m; the outward unit normal there)."""
        d = np.asarray(p_world, dtype=float) - self.point
        along = self.axis * (self.axis @ d)
        radial = d - along
        r = float(np.linalg.norm(radial))
        if r < 1e-12:
            raise ParameterError("point", "the tool is on the cylinder's axis: no nearest "
                                 "surface point")
        u = radial / r
        return self.point + along + self.radius * u, (-u if self.concave else u)


@dataclass
class SteppedWall(_TangentPlaneSurface):
    """A plane with a step: beyond a line on it the surface lies ``depth`` further back.

    The plane through ``point`` with outward ``normal``; ``tangent`` (made
    orthogonal to the normal) is the direction of the slide. Where the tool's
    coordinate along the tangent, (p − point)·t, is at least ``at``, the
    surface is the same plane moved ``depth`` along −normal (a step down,
    away from free space: a tool pressing on it loses contact there and must
    find the surface again).

    Attributes:
        point: (3,) a point of the upper plane, world, m.
        normal: (3,) outward normal (normalized on init).
        tangent: (3,) the slide's direction along the surface.
        at: where the step is, along the tangent from ``point``, m.
        depth: the step's height, m (> 0: the surface drops away).
        contact: the contact law (a plane wall; its point and normal are unused).
    """

    point: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    at: float
    depth: float
    contact: PlaneContact
    n_states: int = field(default=0, init=False)

    def __post_init__(self):
        self.point = np.asarray(self.point, dtype=float)
        self.normal = unit_vector(self.normal)
        t = np.asarray(self.tangent, dtype=float)
        t = t - self.normal * (self.normal @ t)
        if not np.linalg.norm(t) > 1e-9:
            raise ParameterError("tangent", "must not be parallel to the normal")
        self.tangent = t / np.linalg.norm(t)
        if not (np.isfinite(self.at) and np.isfinite(self.depth)):
            raise ParameterError("step", "at and depth must be finite")
        self._init_contact()

    def tangent_plane(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a point of the plane under the tool, world, m; the outward normal)."""
        beyond = self.tangent @ (np.asarray(p_world, dtype=float) - self.point) >= self.at
        return (self.point - self.depth * self.normal if beyond else self.point), self.normal
