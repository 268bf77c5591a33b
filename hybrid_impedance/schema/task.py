"""The task's sections: the axes and their target impedance, the posture impedance.

:class:`Task` is the ``task`` section, from YAML and from Python alike; its base
:class:`_Axes` checks the axes and the positive-definite impedance.
"""

from __future__ import annotations

import difflib
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import field_validator, model_serializer, model_validator

from ..control.controller import SingularityDamping
from ..control.task import AXIS_NAMES
from .base import Finite, KeyedValueError, Live, NonNegFloat, Spec, Vec3, omit_defaults
from .references import ForceReference, Line, Pose, PoseReference, Ramp, Start

__all__ = ["Frame", "Nullspace", "Task"]


class Nullspace(Spec):
    """Joint-space posture impedance in the task's null space (redundant arms).

    Attributes:
        stiffness: N·m/rad, scalar or per joint.
        damping: N·m·s/rad, scalar or per joint.
        posture: rad, one per joint; None: the start posture (solved by IK).
    """

    _key: ClassVar[str] = "task.nullspace"
    stiffness: NonNegFloat | list[NonNegFloat] = 10.0
    damping: NonNegFloat | list[NonNegFloat] = 2.0
    posture: list[Finite] | None = None


class _Axes(Spec):
    """Which task axes are force- and which impedance-controlled, and their impedance."""

    force_axes: list[str]
    impedance_axes: list[str]
    Md: list[Finite]
    Kd: list[Finite]
    Bd: Literal["critical"] | list[Finite] = "critical"

    @field_validator("force_axes", "impedance_axes")
    @classmethod
    def _axes(cls, v: list[str]) -> list[str]:
        for a in v:
            if a not in AXIS_NAMES:
                close = difflib.get_close_matches(a, AXIS_NAMES, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise ValueError(f"unknown axis '{a}'{hint}; valid: {', '.join(AXIS_NAMES)}")
        return v

    @model_validator(mode="after")
    def _sizes(self) -> _Axes:
        axes = self.force_axes + self.impedance_axes
        if not axes:
            raise ValueError("force_axes and impedance_axes are both empty")
        if len(set(axes)) != len(axes):
            raise ValueError(f"an axis is both force- and impedance-controlled: {axes}")
        for name in ("Md", "Kd") + (() if self.Bd == "critical" else ("Bd",)):
            if len(getattr(self, name)) != len(axes):
                raise ValueError(f"{name} has {len(getattr(self, name))} values for "
                                 f"{len(axes)} task axes {axes}")
        self._positive_definite(axes, len(self.force_axes))
        return self

    def _positive_definite(self, axes: list[str], nf: int) -> None:
        """The target impedance (eq 10, 12) must be positive definite.

        Md > 0 and Bd > 0 on every axis, Kd > 0 on impedance axes (Kd ≥ 0 on force axes,
        where it only enters ``Bd: critical``).
        """
        why = "the target impedance must be positive definite"
        for i, ax in enumerate(axes):
            md, kd = self.Md[i], self.Kd[i]
            if md <= 0:
                raise KeyedValueError(f"Md[{i}]", f"desired inertia {md:g} on axis '{ax}' is "
                                      f"not positive; {why}")
            if kd < 0:
                raise KeyedValueError(f"Kd[{i}]", f"negative stiffness {kd:g} on axis '{ax}'; "
                                      f"{why}")
            if kd == 0 and i >= nf:
                raise KeyedValueError(f"Kd[{i}]", f"zero stiffness on impedance axis '{ax}' "
                                      f"leaves its position error unrestored; {why}")
            if self.Bd == "critical":
                if kd == 0:
                    raise KeyedValueError("Bd", f"'critical' gives zero damping on force axis "
                                          f"'{ax}' because its Kd is 0; give Bd explicitly "
                                          "or a positive Kd (eq 10's damping bounds the "
                                          "approach speed)")
            elif self.Bd[i] <= 0:
                raise KeyedValueError(f"Bd[{i}]", f"damping {self.Bd[i]:g} on axis '{ax}' is "
                                      f"not positive; {why}")


class Frame(Spec):
    """The task frame in world, for an environment that is not a plane (``task.frame``).

    Attributes:
        rotation: (3, 3) R_world_task, a rotation matrix (saved as it is).
        position: (3,) p_world_task, m.
    """

    _key: ClassVar[str] = "task.frame"
    rotation: list[list[Finite]]
    position: Vec3

    @field_validator("rotation", mode="before")
    @classmethod
    def _rotation(cls, v: Any) -> Any:
        R = np.asarray(v, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) < 0:
            raise ValueError("is not a rotation matrix")
        return R.tolist()

    @model_validator(mode="before")
    @classmethod
    def _pair(cls, data: Any) -> Any:
        # the pair (R_world_task, p_world_task) the controller's TaskSpace takes
        if isinstance(data, tuple | list) and len(data) == 2:
            return {"rotation": np.asarray(data[0], float).tolist(),
                    "position": np.asarray(data[1], float).tolist()}
        return data


class Task(_Axes):
    """The ``task`` section: the axes and gains, the start, the references, the frame.

    The task frame is attached to the surface: z points into it (opposite to
    the wall's outward normal), x is ``wall.tangent`` projected on the
    surface (default: the world axis most orthogonal to the normal).
    ``frame`` overrides that, for environments that are not a plane.

    Attributes:
        force_axes, impedance_axes: among ``x y z rx ry rz``; force axes come
            first in every per-axis vector.
        Md: desired inertia per axis, kg (kg·m² on rotational axes).
        Kd: desired stiffness per axis, N/m (N·m/rad); unused on force axes.
        Bd: desired damping per axis, N·s/m (N·m·s/rad), or ``"critical"``
            for 2 √(Md Kd).
        start: the start pose, solved by IK from ``seed_posture``.
        seed_posture: (n,) joint seed of that IK (picks the branch), rad.
        motion: the pose reference: a :class:`Line`, any object with
            ``sample(t, p_start, R_start)`` (no YAML form), or None to hold
            the start pose.
        force: the desired force on the force axes: a :class:`Ramp`, any
            object with ``sample(t, n_axes)`` (no YAML form), or None for zero.
        frame: the task frame in world, or None (from the wall's plane).
        nullspace: posture impedance for redundant arms, or None.
        singularity: damping of the task-space inverse near singularities.
    """

    _key: ClassVar[str] = "task"
    start: Start
    seed_posture: list[Finite]
    motion: Annotated[Line | PoseReference | None,
                      Live(Line, (PoseReference, type(None)))] = None
    force: Annotated[Ramp | ForceReference | None,
                     Live(Ramp, (ForceReference, type(None)))] = None
    frame: Frame | None = None
    nullspace: Nullspace | None = None
    singularity: SingularityDamping = SingularityDamping()

    @field_validator("start", mode="before")
    @classmethod
    def _pose_as_start(cls, v: Any) -> Any:
        return Start.of(v) if type(v) is Pose else v  # any pose can be a start

    @field_validator("seed_posture", mode="before")
    @classmethod
    def _angles(cls, v: Any) -> Any:
        return np.asarray(v, dtype=float).tolist() if isinstance(v, np.ndarray) else v

    @model_validator(mode="after")
    def _force_sizes(self) -> Task:
        nf = len(self.force_axes)
        for name in ("start", "end"):
            v = getattr(self.force, name, None)
            if isinstance(v, list) and len(v) != nf:
                raise ValueError(f"force.{name} has {len(v)} values for {nf} force axes")
        return self

    @model_serializer(mode="wrap")
    def _omit_no_frame(self, handler: Any) -> Any:
        return omit_defaults(handler(self), self, "frame")  # saved configs stay as they were
