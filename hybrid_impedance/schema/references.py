"""References: tool poses and desired forces over time.

The ``task.start``, ``task.motion`` and ``task.force`` sections (``Start``,
``Line``, ``Ramp``) and the ``Pose`` they are made of: the same types from
YAML and from Python.

A pose reference is any object with ``sample(t, p_start, R_start)``, a force
reference any object with ``sample(t, n_axes)`` (:class:`PoseReference`,
:class:`ForceReference`); the shipped ones are schema types, so they are
validated once and saved with a run.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin
from pydantic import Field, field_validator, model_serializer, model_validator

from ..control.task import pose_trajectory, ramp
from .base import Finite, NonNegFloat, PosFloat, Spec, omit_defaults, per_axis

__all__ = ["ForceReference", "hold", "Line", "Pose", "PoseReference", "Profile", "Ramp", "Start"]


Profile = Literal["cycloidal", "quintic"]


@runtime_checkable
class PoseReference(Protocol):
    """A tool pose over time, starting at the (solved) start pose."""

    def sample(self, t: np.ndarray, p_start: np.ndarray, R_start: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Reference on the times t (N,).

        Returns:
            p (N, 3) m, R (N, 3, 3), twist v (N, 6) and its derivative a (N, 6) in
            world axes ([linear; angular], m/s, rad/s, m/s², rad/s²).
        """


@runtime_checkable
class ForceReference(Protocol):
    """The desired force of the tool on the surface, per force axis, over time."""

    def sample(self, t: np.ndarray, n_axes: int) -> np.ndarray:
        """(N, n_axes) desired force on the force axes, task frame, N (N·m on rotational axes)."""


class Pose(Spec):
    """A tool pose in world: position (m) and orientation.

    Give the orientation as roll-pitch-yaw angles (rad, ``R = Rz(y) Ry(p)
    Rx(r)``, Pinocchio's convention) or as a rotation matrix, or neither: a
    start pose then keeps the seed posture's orientation, an end pose the
    start's. A rotation matrix is saved as its rpy angles.
    """

    _key: ClassVar[str] = "pose"
    position: list[float]
    rpy: list[float] | None = None
    rotation: list[list[float]] | None = Field(None, exclude=True)

    @field_validator("position", "rpy", mode="before")
    @classmethod
    def _vec3(cls, v, info):
        if v is None and info.field_name == "rpy":
            return v
        a = np.asarray(v, dtype=float) if not isinstance(v, str) else np.zeros(0)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            what = "values" if info.field_name == "position" else "angles"
            raise ValueError(f"needs 3 finite {what}, got {np.ravel(a).tolist()}")
        return a.tolist()

    @field_validator("rotation", mode="before")
    @classmethod
    def _rotation(cls, v):
        if v is None:
            return v
        R = np.asarray(v, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) < 0:
            raise ValueError("is not a rotation matrix")
        return R.tolist()

    @model_validator(mode="after")
    def _one_orientation(self) -> Pose:
        if self.rotation is not None:  # saved as rpy; the matrix is what is used
            rpy = pin.rpy.matrixToRpy(np.array(self.rotation)).tolist()
            if self.rpy is not None and self.rpy != rpy:  # (a revalidated pose has both)
                raise ValueError("give rpy or rotation, not both")
            object.__setattr__(self, "rpy", rpy)
        return self

    def R(self, default: np.ndarray) -> np.ndarray:
        """(3, 3) orientation; ``default`` when none was given."""
        if self.rotation is not None:
            return np.asarray(self.rotation, dtype=float)
        if self.rpy is not None:
            return pin.rpy.rpyToMatrix(*np.asarray(self.rpy, dtype=float))
        return np.asarray(default, dtype=float)

    @property
    def oriented(self) -> bool:
        """Whether an orientation was given."""
        return self.rpy is not None


class Start(Pose):
    """The start pose (the YAML ``task.start``): a :class:`Pose` on the wall.

    Attributes:
        standoff: the tool starts this far (m) in front of ``position`` along
            the wall's outward normal; ``position`` itself lies on the wall.
        on_wall: require the start on the surface (within 1 µm, or at
            ``standoff``); off for an environment with no surface at the start.
    """

    _key: ClassVar[str] = "task.start"
    standoff: NonNegFloat = 0.0
    on_wall: bool = True

    @model_serializer(mode="wrap")
    def _omit_default_on_wall(self, handler: Any) -> Any:
        return omit_defaults(handler(self), self, "on_wall")  # saved configs stay as they were

    @classmethod
    def of(cls, pose: Pose, **changes: Any) -> Start:
        """A start at ``pose`` (its rotation matrix kept exactly), with ``changes``."""
        return cls(**{**pose.model_dump(), "rotation": pose.rotation, **changes})


class Line(Spec):
    """Straight line from the start pose to ``end`` (orientation along the SO(3) geodesic).

    The YAML ``task.motion``.

    Attributes:
        end: end pose (orientation omitted: the start's).
        duration: s.
        profile: ``cycloidal`` or ``quintic`` (zero velocity at both ends).
        start_time: s; the pose is held before and after.
        check_reachable: IK along the simulated part of the path before running
            (20 points); off to study what happens beyond reach.
    """

    _key: ClassVar[str] = "task.motion"
    end: Pose
    duration: PosFloat
    profile: Profile = "cycloidal"
    start_time: NonNegFloat = 0.0
    check_reachable: bool = True

    def sample(self, t, p_start, R_start):
        """Position, orientation, twist and its derivative on the times t (N,)."""
        return pose_trajectory(t, p_start, np.asarray(self.end.position, float), R_start,
                               self.end.R(R_start), self.duration, self.profile, self.start_time)


def hold(t: np.ndarray, p_start: np.ndarray, R_start: np.ndarray):
    """The start pose at every time t (N,), zero twist: the reference of ``motion: null``."""
    N = len(t)
    return (np.tile(p_start, (N, 1)), np.tile(R_start, (N, 1, 1)), np.zeros((N, 6)),
            np.zeros((N, 6)))


class Ramp(Spec):
    """Force from ``start`` to ``end`` over ``duration`` (scalar or one value per force axis).

    Attributes:
        start, end: N (N·m on rotational axes).
        duration, start_time: s; held before and after.
        profile: ``cycloidal`` or ``quintic``.
    """

    _key: ClassVar[str] = "task.force"
    _positional: ClassVar[tuple[str, ...]] = ("end", "duration", "start", "profile",
                                              "start_time")
    start: Finite | list[Finite] = 0.0
    end: Finite | list[Finite]
    duration: PosFloat
    profile: Profile = "cycloidal"
    start_time: NonNegFloat = 0.0

    def sample(self, t, n_axes):
        """(N, n_axes) desired force on the times t (N,)."""
        return ramp(t, per_axis(self.start, n_axes, "force.start"),
                    per_axis(self.end, n_axes, "force.end"), self.duration, self.profile,
                    self.start_time)
