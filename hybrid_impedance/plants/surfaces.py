"""Surfaces that are not one plane: a cylinder (the normal turns along a slide) and a step.

Both keep the paper's Mills–Lockhorst contact (eq 8–9) and its frictionless
normal force; only the geometry changes. At every evaluation the surface is
replaced by its tangent plane at the point of the surface nearest to the tool,
and that plane's force is the compiled wall's
(:func:`~hybrid_impedance.kernels.plant.wall_force`): one implementation of
eq 8–9 for every shape. They are environments written in Python, so a plant
calls them from every integrator stage (the plant's Python path; the same
physics, slower).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..errors import ParameterError
from ..kernels import plant as _k
from .environments import NO_FORCE, Environment, _unit_normal


def _mills_lockhorst(point: np.ndarray, normal: np.ndarray, Ke1: float, Ke2: float,
                     Be: float, p_world: np.ndarray, s: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Eq 8–9 on the plane (point, normal): the force on the tool, N, and ẋ_i, m/s."""
    env = np.array([_k.MILLS_LOCKHORST, *normal, float(normal @ point), Ke1 + Ke2, Ke2,
                    Ke2 / Be])
    F, ds = np.empty(3), np.zeros(1)
    touch = _k.wall_force(env, np.asarray(p_world, dtype=float), np.zeros(3),
                          np.asarray(s, dtype=float), F, ds)
    return (F if touch else NO_FORCE), ds


def _check_gains(Ke1: float, Ke2: float, Be: float) -> None:
    for name, value in (("Ke1", Ke1), ("Ke2", Ke2), ("Be", Be)):
        if not value > 0:
            raise ParameterError(name, f"must be positive, got {value}")


@dataclass
class CylinderWall(Environment):
    """A cylinder pressed from outside (convex) or inside (concave), Mills–Lockhorst contact.

    The axis passes through ``point`` along ``axis``; r is the tool point's
    distance from the axis and u its radial unit vector. The surface's
    outward normal (towards free space) is u outside the cylinder (convex)
    and −u inside it (concave), and the depth behind the surface is
    δ = R − r (convex) or r − R (concave). The force is eq 8–9 on the
    tangent plane at the nearest surface point, so along the local normal:
    as the tool slides around the axis, the normal turns with it.

    Attributes:
        point: (3,) a point of the axis, world, m.
        axis: (3,) the axis direction (normalized on init).
        radius: R, m.
        Ke1, Ke2: stiffnesses, N/m; Be: damping, N·s/m (eq 8–9).
        concave: press on the inside of the cylinder instead of the outside.
    """

    point: np.ndarray
    axis: np.ndarray
    radius: float
    Ke1: float
    Ke2: float
    Be: float
    concave: bool = False
    n_states: int = field(default=1, init=False)
    uses_velocity: ClassVar[bool] = False

    def __post_init__(self):
        self.point = np.asarray(self.point, dtype=float)
        self.axis = _unit_normal(self.axis)
        if not self.radius > 0:
            raise ParameterError("radius", f"must be positive, got {self.radius}")
        _check_gains(self.Ke1, self.Ke2, self.Be)

    def surface_normal(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the nearest surface point, world, m; the outward unit normal there)."""
        d = np.asarray(p_world, dtype=float) - self.point
        radial = d - self.axis * (self.axis @ d)
        r = float(np.linalg.norm(radial))
        if r < 1e-12:
            raise ParameterError("point", "the tool is on the cylinder's axis: no nearest "
                                 "surface point")
        u = radial / r
        surface = self.point + self.axis * (self.axis @ d) + self.radius * u
        return surface, (-u if self.concave else u)

    def penetration(self, p_world: np.ndarray) -> float:
        """Signed depth of p behind the surface, m (negative in free space)."""
        surface, normal = self.surface_normal(p_world)
        return float(normal @ (surface - np.asarray(p_world, dtype=float)))

    def force_and_rate(self, p_world, v_world, s):
        """Eq 8–9 along the local normal of the nearest surface point."""
        surface, normal = self.surface_normal(p_world)
        return _mills_lockhorst(surface, normal, self.Ke1, self.Ke2, self.Be, p_world, s)


@dataclass
class SteppedWall(Environment):
    """A plane with a step: beyond a line on it the surface lies ``depth`` further back.

    The plane through ``point`` with outward ``normal``; ``tangent`` (made
    orthogonal to the normal) is the direction of the slide. Where the tool's
    coordinate along the tangent, (p − point)·t, is at least ``at``, the
    surface is the same plane moved ``depth`` along −normal (a step down,
    away from free space: a tool pressing on it loses contact there and must
    find the surface again). Mills–Lockhorst contact (eq 8–9) on the plane
    under the tool.

    Attributes:
        point: (3,) a point of the upper plane, world, m.
        normal: (3,) outward normal (normalized on init).
        tangent: (3,) the slide's direction along the surface.
        at: where the step is, along the tangent from ``point``, m.
        depth: the step's height, m (> 0: the surface drops away).
        Ke1, Ke2: stiffnesses, N/m; Be: damping, N·s/m (eq 8–9).
    """

    point: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    at: float
    depth: float
    Ke1: float
    Ke2: float
    Be: float
    n_states: int = field(default=1, init=False)
    uses_velocity: ClassVar[bool] = False

    def __post_init__(self):
        self.point = np.asarray(self.point, dtype=float)
        self.normal = _unit_normal(self.normal)
        t = np.asarray(self.tangent, dtype=float)
        t = t - self.normal * (self.normal @ t)
        if not np.linalg.norm(t) > 1e-9:
            raise ParameterError("tangent", "must not be parallel to the normal")
        self.tangent = t / np.linalg.norm(t)
        if not np.isfinite(self.at) or not np.isfinite(self.depth):
            raise ParameterError("step", "at and depth must be finite")
        _check_gains(self.Ke1, self.Ke2, self.Be)

    def plane_at(self, p_world: np.ndarray) -> np.ndarray:
        """A point of the surface's plane under the tool, world, m."""
        beyond = self.tangent @ (np.asarray(p_world, dtype=float) - self.point) >= self.at
        return self.point - self.depth * self.normal if beyond else self.point

    def penetration(self, p_world: np.ndarray) -> float:
        """Signed depth of p behind the surface under it, m (negative in free space)."""
        return float(self.normal @ (self.plane_at(p_world) - np.asarray(p_world, dtype=float)))

    def force_and_rate(self, p_world, v_world, s):
        """Eq 8–9 on the plane under the tool."""
        return _mills_lockhorst(self.plane_at(p_world), self.normal, self.Ke1, self.Ke2,
                                self.Be, p_world, s)
