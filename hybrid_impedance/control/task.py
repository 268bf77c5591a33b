"""The task frame, its controlled axes, and reference trajectories.

The task frame is fixed in world. Its six axes are named ``x, y, z`` (linear)
and ``rx, ry, rz`` (angular), expressed in the task frame. A task selects m of
them (1 ≤ m ≤ 6): force-controlled axes first, then impedance-controlled ones;
that ordering is the task vector of eq 14, ẍ_t = [ẍ_tf; ẍ_ti].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import TaskError, UnknownNameError
from ..kernels import control as _kc

AXIS_NAMES = ("x", "y", "z", "rx", "ry", "rz")


class AxisNameError(UnknownNameError):
    """A task axis name that is not one of x, y, z, rx, ry, rz."""

    kind = "task axis"


def unit(v: np.ndarray) -> np.ndarray:
    """V / ‖v‖ without overflow for huge components (zero stays zero)."""
    v = np.asarray(v, dtype=float)
    norm = np.linalg.norm(v)
    if 1e-150 < norm < 1e150:  # the plain formula, bit for bit, where it is safe
        return v / norm
    scale = np.max(np.abs(v)) if v.size else 0.0
    if scale == 0 or not np.isfinite(scale):
        return v * 0.0 if scale == 0 else v
    v = v / scale
    return v / np.linalg.norm(v)


def frame_from_normal(normal: Sequence[float] | np.ndarray,
                      tangent: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
    """Rotation R_world_task of a task frame aligned with a surface.

    The task z axis points *into* the surface (opposite to its outward
    ``normal``), so a positive force along z is the tool pushing on the
    surface and a positive z coordinate is penetration. The task x axis is
    ``tangent`` projected on the surface (default: the world axis most
    orthogonal to the normal); y completes a right-handed frame.

    Returns:
        (3, 3) rotation whose columns are the task axes in world coordinates.

    Raises:
        TaskError: zero normal, or a tangent parallel to the normal.
    """
    n = np.asarray(normal, dtype=float)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(unit(n)) < 1e-12:
        raise TaskError(f"surface normal must be a non-zero 3-vector, got {np.ravel(n).tolist()}")
    z = -unit(n)
    if tangent is None:
        tangent = np.eye(3)[int(np.argmin(np.abs(z)))]
    t = np.asarray(tangent, dtype=float)
    if t.shape == (3,) and np.all(np.isfinite(t)) and not 1e-150 < np.linalg.norm(t) < 1e150:
        t = unit(t)  # only where the projection below would overflow or underflow
    x = t - z * (t @ z)
    if t.shape != (3,) or not np.linalg.norm(x) >= 1e-9:
        raise TaskError(f"wall.tangent {np.ravel(t).tolist()} is parallel to the normal "
                        f"{n.tolist()}")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


@dataclass(frozen=True)
class TaskSpace:
    """A fixed task frame and the axes a hybrid impedance controller acts on.

    Attributes:
        R_world_task: (3, 3) task frame orientation in world.
        p_world_task: (3,) task frame origin in world, m.
        force_axes: names of force-controlled axes (eq 10–11).
        impedance_axes: names of impedance-controlled axes (eq 12–13).
    """

    R_world_task: np.ndarray
    p_world_task: np.ndarray
    force_axes: tuple[str, ...]
    impedance_axes: tuple[str, ...]
    P: np.ndarray = field(init=False, repr=False)
    # Cached in __post_init__, not an argument:
    _has_rot: bool = field(init=False, repr=False, compare=False)
    _pair: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        axes = tuple(self.force_axes) + tuple(self.impedance_axes)
        for a in axes:
            if a not in AXIS_NAMES:
                raise AxisNameError(a, AXIS_NAMES)
        if len(set(axes)) != len(axes):
            raise TaskError(f"a task axis is listed twice: {list(axes)}")
        if not axes:
            raise TaskError("the task selects no axis")
        R = np.asarray(self.R_world_task, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) < 0:
            raise TaskError("R_world_task is not a rotation matrix")
        object.__setattr__(self, "R_world_task", R)
        object.__setattr__(self, "p_world_task", np.asarray(self.p_world_task, dtype=float))
        object.__setattr__(self, "force_axes", tuple(self.force_axes))
        object.__setattr__(self, "impedance_axes", tuple(self.impedance_axes))
        E = np.zeros((6, 6))  # world twist -> task-frame twist
        E[:3, :3] = R.T
        E[3:, 3:] = R.T
        idx = [AXIS_NAMES.index(a) for a in axes]
        P = E[idx]
        object.__setattr__(self, "P", P)
        # a step skips the SO(3) log when no rotational axis is used
        object.__setattr__(self, "_has_rot", any(a.startswith("r") for a in axes))
        object.__setattr__(self, "_pair", (np.empty((3, 3)), np.empty((3, 3))))

    @property
    def axes(self) -> tuple[str, ...]:
        """All controlled axes in task-vector order (force first)."""
        return self.force_axes + self.impedance_axes

    @property
    def m(self) -> int:
        """Task dimension."""
        return len(self.axes)

    @property
    def force_mask(self) -> np.ndarray:
        """(m,) True on force-controlled rows."""
        return np.array([a in self.force_axes for a in self.axes])

    def project(self, vec6_world: np.ndarray) -> np.ndarray:
        """Task-frame components (m,) or (m, k) of a world 6-vector or 6×k matrix."""
        return self.P @ vec6_world

    def rotations(self, R_world: np.ndarray, R_ref: np.ndarray | None = None,
                  out: np.ndarray | None = None) -> np.ndarray:
        """(6,) the rotation vectors the task's rotational rows use.

        [log(R_world_taskᵀ R) (the coordinates, task axes); log(R_ref Rᵀ) (the
        error, world axes)], both on SO(3) by Pinocchio's ``log3``; zeros when the
        task has no rotational axis (or, for the second, no R_ref).
        """
        rot = np.zeros(6) if out is None else out
        if self._has_rot:
            A, B = self._pair
            _kc.rotation_pair(self.R_world_task, R_world, R_world if R_ref is None else R_ref,
                              A, B)
            rot[:3] = pin.log3(A)
            if R_ref is not None:
                rot[3:] = pin.log3(B)
        return rot

    def error(self, p_world: np.ndarray, R_world: np.ndarray,
              p_ref: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
        """E = x_d − x on every task axis (m,), m and rad.

        Translational rows are the reference minus the tool position, in task
        axes; rotational rows are the rotation vector log(R_ref Rᵀ), taken on
        SO(3) (no Euler angles), in task axes.
        """
        e = np.empty(self.m)
        _kc.task_error(self.P, np.asarray(p_ref, float), np.asarray(p_world, float),
                       self.rotations(R_world, R_ref)[3:], e)
        return e

    def coordinates(self, p_world: np.ndarray, R_world: np.ndarray) -> np.ndarray:
        """Task coordinates x (m,).

        Position relative to the task origin in task axes; orientation as the
        rotation vector log(R_world_taskᵀ R) in task axes.
        """
        x = np.empty(self.m)
        _kc.task_coordinates(self.P, self.p_world_task, self.R_world_task,
                             np.asarray(p_world, float), self.rotations(R_world)[:3], x)
        return x


    def coordinates_batch(self, p_world: np.ndarray, R_world: np.ndarray) -> np.ndarray:
        """Task coordinates (N, m) of N poses: p_world (N, 3), R_world (N, 3, 3)."""
        p_world = np.ascontiguousarray(p_world, dtype=float)
        rot = np.zeros((len(p_world), 3))
        if self._has_rot:
            for k, R in enumerate(R_world):
                rot[k] = self.rotations(R)[:3]
        x = np.empty((len(p_world), self.m))
        _kc.task_coordinates_batch(self.P, self.p_world_task, self.R_world_task, p_world, rot,
                                   x)
        return x


def profile(kind: str, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A normalized motion profile s(τ) from 0 to 1 over τ ∈ [0, 1], held after.

    Args:
        kind: ``"cycloidal"`` (s = τ − sin(2πτ)/2π: zero velocity and
            acceleration at both ends) or ``"quintic"`` (minimum jerk).
        tau: normalized times (any shape).

    Returns:
        s, ds/dτ, d²s/dτ², each the shape of tau.
    """
    t = np.clip(tau, 0.0, 1.0)
    inside = (tau >= 0.0) & (tau <= 1.0)
    if kind == "cycloidal":
        s = t - np.sin(2 * np.pi * t) / (2 * np.pi)
        ds = 1 - np.cos(2 * np.pi * t)
        dds = 2 * np.pi * np.sin(2 * np.pi * t)
    elif kind == "quintic":
        s = 10 * t**3 - 15 * t**4 + 6 * t**5
        ds = 30 * t**2 - 60 * t**3 + 30 * t**4
        dds = 60 * t - 180 * t**2 + 120 * t**3
    else:
        raise TaskError(f"unknown profile '{kind}'; valid: cycloidal, quintic")
    return s, np.where(inside, ds, 0.0), np.where(inside, dds, 0.0)


@dataclass(frozen=True)
class SampledReference:
    """References on the control grid, N samples.

    Attributes:
        t: (N,) sample times, s.
        p: (N, 3) reference tool position in world, m.
        R: (N, 3, 3) reference tool orientation in world.
        v: (N, 6) reference twist [linear; angular] in world axes.
        a: (N, 6) reference acceleration (time derivative of v).
        f_d: (N, m) desired force of the end-effector on the environment in
            task axes, N (or N·m); only force-axis columns are used.
    """

    t: np.ndarray
    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    a: np.ndarray
    f_d: np.ndarray


def pose_trajectory(t: np.ndarray, p_start, p_end, R_start, R_end, duration: float,
                    kind: str = "cycloidal", t0: float = 0.0):
    """Straight-line position and geodesic orientation from start to end pose.

    Position moves along p_start → p_end, orientation along the SO(3)
    geodesic, both with the same profile over [t0, t0 + duration], held after.

    Returns:
        (p (N,3), R (N,3,3), v (N,6), a (N,6)).
    """
    p_start, p_end = np.asarray(p_start, float), np.asarray(p_end, float)
    R_start, R_end = np.asarray(R_start, float), np.asarray(R_end, float)
    s, ds, dds = profile(kind, (np.asarray(t) - t0) / duration)
    dp = p_end - p_start
    w = R_start @ pin.log3(R_start.T @ R_end)  # world-axes rotation vector of the whole move
    p = p_start + s[:, None] * dp
    R = np.stack([pin.exp3(R_start.T @ w * si) for si in s])
    R = R_start @ R
    v = np.hstack([ds[:, None] * dp, ds[:, None] * w]) / duration
    # duration * duration: the same bits as duration**2, but inf rather than an
    # OverflowError for an absurdly long motion
    a = np.hstack([dds[:, None] * dp, dds[:, None] * w]) / (duration * duration)
    return p, R, v, a


def ramp(t: np.ndarray, start, end, duration: float, kind: str = "cycloidal",
         t0: float = 0.0) -> np.ndarray:
    """Values from start to end (each (k,)) with a profile; (N, k)."""
    start, end = np.atleast_1d(np.asarray(start, float)), np.atleast_1d(np.asarray(end, float))
    s, _, _ = profile(kind, (np.asarray(t) - t0) / duration)
    return start + s[:, None] * (end - start)
