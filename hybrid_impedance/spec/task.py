"""The task's sections: the axes and their target impedance, the posture impedance.

:class:`HybridTask` is the API's form (with the frame), :class:`Task` the
YAML ``task`` section (with the start and the references); both share
:class:`_Axes`, where the axes and the positive-definite impedance are checked.
"""

from __future__ import annotations

import difflib
from typing import Any, ClassVar, Literal

from pydantic import field_validator, model_validator

from ..control.controller import SingularityDamping
from ..control.task import AXIS_NAMES
from .base import Finite, KeyedValueError, NonNegFloat, Spec, Vec3
from .references import ForceReference, Motion, PoseReference, Ramp, Start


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


class HybridTask(_Axes):
    """The API's task: axes and gains, and where the task frame is.

    The task frame is attached to the surface: z points into it (opposite to
    the wall's outward normal), x is ``tangent`` projected on the surface
    (default: the world axis most orthogonal to the normal). ``frame``
    overrides that, for environments that are not a plane.

    Attributes:
        force_axes, impedance_axes: among ``x y z rx ry rz``; force axes come
            first in every per-axis vector.
        Md: desired inertia per axis, kg (kg·m² on rotational axes).
        Kd: desired stiffness per axis, N/m (N·m/rad); unused on force axes.
        Bd: desired damping per axis, N·s/m (N·m·s/rad), or ``"critical"``
            for 2 √(Md Kd).
        tangent: (3,) world direction of the task x axis (YAML ``wall.tangent``).
        frame: (R_world_task (3, 3), p_world_task (3,)) or None (no YAML form).
        nullspace: posture impedance for redundant arms, or None.
        singularity: damping of the task-space inverse near singularities.
    """

    _key: ClassVar[str] = "task"
    tangent: Vec3 | None = None
    frame: Any = None
    nullspace: Nullspace | None = None
    singularity: SingularityDamping = SingularityDamping()


class Task(_Axes):
    """The YAML ``task`` section: the axes and gains, the start, the references."""

    _key: ClassVar[str] = "task"
    start: Start
    seed_posture: list[Finite]
    motion: Motion | PoseReference
    force: Ramp | ForceReference
    nullspace: Nullspace | None = None
    singularity: SingularityDamping = SingularityDamping()

    @model_validator(mode="after")
    def _force_sizes(self) -> Task:
        nf = len(self.force_axes)
        for name in ("start", "end"):
            v = getattr(self.force, name, None)
            if isinstance(v, list) and len(v) != nf:
                raise ValueError(f"force.{name} has {len(v)} values for {nf} force axes")
        return self
