"""The experiment schema: one set of types for the YAML config and the Python API.

A :class:`Case` is everything one simulation needs, in the layout of a
``hic-run`` config file; an :class:`Experiment` is a config file (a base
case, named cases, reference numbers). The sections are the API's own types,
so YAML is validated into exactly the objects a Python user builds, and a run
is saved by dumping them. A section may hold a live object instead (a loaded
estimate model, any environment or reference): such a case runs but has no
YAML form (:attr:`Case.serialisable`). docs/design.md argues the choice;
CONTRIBUTING.md says how to add a section (one type, one field on ``Case``).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator, model_serializer, model_validator

from .compensators import LearningRule
from .controller import SingularityDamping
from .environment import Environment, KelvinVoigtWall, MillsLockhorstWall
from .errors import ConfigError, ParameterError
from .limits import Limits
from .model import Friction, RobotModel
from .plants.base import Plant
from .plants.options import MujocoOptions
from .references import ForceReference, Motion, PoseReference, Ramp, Start
from .schema import (
    Finite,
    Int,
    KeyedValueError,
    NonNegFloat,
    Num,
    PosFloat,
    Seed,
    Spec,
    Vec3,
    omit_defaults,
)
from .sensors import SensorSpec
from .task import AXIS_NAMES

MAX_SUBSTEPS = 1000
Scale = PosFloat | Annotated[list[PosFloat], Field(min_length=1)]


def per_axis(v: Any, n: int, key: str) -> np.ndarray:
    """(n,) float array from a scalar or n values.

    Raises:
        ConfigError: on ``key``, when v has neither 1 nor n values.
    """
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.shape != (n,):
        raise ConfigError(key, f"needs 1 or {n} values, got {a.size}")
    return a


# --------------------------------------------------------------------------- the controller's


class Perturbation(Spec):
    """The controller's model: the plant's inertial parameters scaled per body.

    Each factor is a scalar or one per joint body; mass, centre-of-mass vector
    and rotational inertia are scaled (the paper's "20 % in all the terms" is
    ``Perturbation(1.2, 1.2, 1.2)``). ``Perturbation()`` is a perfect model.
    """

    _key: ClassVar[str] = "estimate"
    mass_scale: Scale = 1.0
    com_scale: Scale = 1.0
    inertia_scale: Scale = 1.0

    @classmethod
    def uniform(cls, scale: float) -> Perturbation:
        """Every inertial term times ``scale``."""
        return cls(mass_scale=scale, com_scale=scale, inertia_scale=scale)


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


class NoCompensation(Spec):
    """Φ = 0: the plain hybrid impedance controller."""

    _key: ClassVar[str] = "compensator"
    type: Literal["none"] = "none"


class NetworkInit(Spec):
    """The network's initial weights.

    ``offline`` (trained on a run without compensation), ``random`` (seeded), or
    ``file`` (an .npz written by an earlier run).
    """

    _key: ClassVar[str] = "compensator.init"
    method: Literal["offline", "random", "file"] = "offline"
    epochs: Annotated[Int, Field(ge=1)] = 20
    seed: Seed | None = None  # None: the case's top-level ``seed``
    scale: PosFloat = 0.1
    file: str | None = None

    @model_validator(mode="after")
    def _file(self) -> NetworkInit:
        if self.method == "file" and not self.file:
            raise KeyedValueError("file", "init 'file' needs 'file: path/to/weights.npz'")
        return self


_INIT_KEYS = ("epochs", "seed", "scale", "file")


class NeuralNetwork(Spec):
    """The paper's network (§4.2) with backpropagation on ε (eq 22–26).

    ``NeuralNetwork(hidden, eta, alpha, init="offline", epochs=20, seed=None,
    scale=0.1, file=None)``: the initial-weights keywords may be given flat
    (as here) or as ``init=NetworkInit(...)`` (the YAML ``compensator.init``).

    Attributes:
        hidden: log-sigmoid neurons.
        eta, alpha: learning rate η and momentum α.
        init: ``offline`` (trained on the uncompensated run of the same
            experiment, ``epochs`` passes), ``random`` (seeded, σ = ``scale``)
            or ``file`` (an ``.npz`` written by an earlier run).
        learning: the on-line update rule (default the paper's backpropagation;
            :class:`~hybrid_impedance.compensators.LearningRule` for the bounded
            ones; YAML ``compensator.learning``).
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["nn"] = "nn"
    hidden: Annotated[Int, Field(ge=1)] = 10
    eta: PosFloat = 0.08
    alpha: Annotated[Num, Field(ge=0, lt=1)] = 0.8
    init: NetworkInit = NetworkInit()
    learning: LearningRule = LearningRule()

    @model_validator(mode="after")
    def _leakage(self) -> NeuralNetwork:
        try:
            self.learning.check_leakage(self.eta, self.alpha)
        except ParameterError as exc:
            raise KeyedValueError(f"learning.{exc.key}", exc.message) from None
        return self

    @model_serializer(mode="wrap")
    def _omit_default_learning(self, handler: Any) -> Any:
        return omit_defaults(handler(self), self, "learning")  # the paper's rule: as before

    @model_validator(mode="before")
    @classmethod
    def _flat_init(cls, data: Any) -> Any:
        if isinstance(data, dict) and (isinstance(data.get("init"), str)
                                       or any(k in data for k in _INIT_KEYS)):
            data = dict(data)
            init = {k: data.pop(k) for k in _INIT_KEYS if k in data}
            if isinstance(data.get("init"), str):
                init["method"] = data["init"]
            data["init"] = init
        return data

    def seed_in(self, case_seed: int) -> int:
        """The seed of the network's random numbers: ``init.seed``, else the case's."""
        return case_seed if self.init.seed is None else self.init.seed


def _default_type(v: Any) -> Any:
    """``compensator`` without a ``type`` is ``none``.

    The network's keys beside ``type: none`` are ignored (configs resolved
    before this release carry them).
    """
    if not isinstance(v, dict):
        return v
    v = dict(v, type=v.get("type", "none"))
    if v["type"] == "none":
        v = {k: x for k, x in v.items() if k not in ("hidden", "eta", "alpha", "init")}
    return v


CompensatorSpec = Annotated[NoCompensation | NeuralNetwork, Field(discriminator="type")]


# --------------------------------------------------------------------------- the plant's


class Robot(Spec):
    """The arm, as a URDF file, and its joint friction (the plant's only)."""

    _key: ClassVar[str] = "robot"
    urdf: str
    tool_frame: str
    package_dirs: list[str] = []
    locked_joints: list[str] = []
    q_lock: list[Finite] | None = None
    friction: Friction = Friction()

    def load(self) -> RobotModel:
        """The arm (not cached; :func:`hybrid_impedance.experiment.load_robot` caches)."""
        from .errors import FrameNotFoundError, JointNotFoundError
        from .urdf import load_urdf

        try:
            return load_urdf(self.urdf, self.tool_frame, package_dirs=self.package_dirs,
                             locked_joints=self.locked_joints, q_lock=self.q_lock)
        except (FrameNotFoundError, JointNotFoundError) as exc:  # name the config key
            key = "robot.tool_frame" if isinstance(exc, FrameNotFoundError) \
                else "robot.locked_joints"
            exc.args = (f"{key}: {exc}",)
            raise


class Wall(Spec):
    """A plane wall, and the task frame's x direction on it.

    ``model`` picks the contact law: ``mills_lockhorst`` (the paper's, eq 8-9;
    ``Ke1``, ``Ke2``, ``Be``) or ``kelvin_voigt`` (f = K d + B ḋ, MuJoCo's
    native contact; ``K``, ``B``, ``contact_offset``). ``friction`` is the
    Coulomb coefficient along the surface, modelled by the MuJoCo plant only.
    """

    _key: ClassVar[str] = "wall"
    type: Literal["mills_lockhorst"] = "mills_lockhorst"
    model: Literal["mills_lockhorst", "kelvin_voigt"] = "mills_lockhorst"
    point: Vec3
    normal: Vec3
    tangent: Vec3 | None = None
    Ke1: PosFloat | None = None
    Ke2: PosFloat | None = None
    Be: PosFloat | None = None
    K: PosFloat | None = None                 # kelvin_voigt stiffness, N/m
    B: NonNegFloat | None = None              # kelvin_voigt damping, N·s/m
    contact_offset: NonNegFloat = 0.0         # kelvin_voigt, m
    friction: NonNegFloat = 0.0               # Coulomb μ (plant.engine: mujoco)

    @model_validator(mode="after")
    def _model_keys(self) -> Wall:
        need = ("Ke1", "Ke2", "Be") if self.model == "mills_lockhorst" else ("K", "B")
        other = ("K", "B") if self.model == "mills_lockhorst" else ("Ke1", "Ke2", "Be")
        for key in need:
            if getattr(self, key) is None:
                raise KeyedValueError(key, f"required key is missing (wall.model {self.model} "
                                      f"needs {', '.join(need)})")
        for key in other:
            if getattr(self, key) is not None:
                raise KeyedValueError(key, f"is not a parameter of wall.model {self.model}")
        if self.model == "mills_lockhorst" and self.contact_offset:
            raise KeyedValueError("contact_offset", "only for wall.model kelvin_voigt")
        return self

    def build(self) -> MillsLockhorstWall | KelvinVoigtWall:
        """The environment this section describes."""
        try:
            if self.model == "kelvin_voigt":
                return KelvinVoigtWall(np.array(self.point), np.array(self.normal),
                                       float(self.K), float(self.B),  # type: ignore[arg-type]
                                       self.contact_offset, self.friction)
            if self.friction:
                raise ParameterError("friction", "the mills_lockhorst wall is frictionless; "
                                     "surface friction needs wall.model: kelvin_voigt on "
                                     "plant.engine: mujoco")
            return MillsLockhorstWall(np.array(self.point), np.array(self.normal),
                                      float(self.Ke1), float(self.Ke2),  # type: ignore[arg-type]
                                      float(self.Be))  # type: ignore[arg-type]
        except ParameterError as exc:
            raise ConfigError(f"wall.{exc.key}", exc.message) from None


class PlantChoice(Spec):
    """The physics engine of the true arm: ours (``pinocchio``) or ``mujoco``.

    ``engine`` may also be a callable ``(robot, friction, environment,
    control_period) -> Plant`` from Python (no YAML form).
    """

    _key: ClassVar[str] = "plant"
    engine: Literal["pinocchio", "mujoco"] | Callable[..., Plant] = "pinocchio"
    mujoco: MujocoOptions = MujocoOptions()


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


# --------------------------------------------------------------------------- the run


class Simulation(Spec):
    """Duration, control period, integration and the bounds checked every cycle."""

    _key: ClassVar[str] = "simulation"
    duration: PosFloat
    control_period: PosFloat = 0.001
    integration_step: PosFloat | None = None
    integrator: Literal["rk4", "euler", "imex"] = "rk4"
    torque_limit: Literal["none", "saturate", "stop"] = "none"
    limits: Limits = Limits()
    max_samples: Annotated[Int, Field(ge=1)] = 1_000_000
    eps_tolerance: PosFloat = 0.1

    @model_validator(mode="after")
    def _steps(self) -> Simulation:
        h = self.integration_step or self.control_period
        ratio = self.control_period / h
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise KeyedValueError("integration_step", f"control_period {self.control_period:g} "
                                  f"s is not a whole multiple of integration_step {h:g} s")
        if ratio > MAX_SUBSTEPS + 0.5:
            raise KeyedValueError("integration_step", f"{h:g} s gives {ratio:.0f} integration "
                                  f"steps per control period (at most {MAX_SUBSTEPS})")
        if self.duration < self.control_period:
            raise KeyedValueError("duration", f"{self.duration:g} s is shorter than one "
                                  f"control period ({self.control_period:g} s)")
        n = self.duration / self.control_period
        if n > self.max_samples:
            raise KeyedValueError("duration", f"{self.duration:g} s at a control period of "
                                  f"{self.control_period:g} s is {n:.3g} samples, more than "
                                  f"max_samples = {self.max_samples}; raise "
                                  "simulation.max_samples if you mean it (each sample keeps "
                                  "about 0.5 kB of log in memory)")
        return self

    @property
    def substeps(self) -> int:
        """Integration steps per control period."""
        return max(1, round(self.control_period / (self.integration_step or self.control_period)))

    @property
    def n_samples(self) -> int:
        """Control samples in the run."""
        return int(math.floor(self.duration / self.control_period + 1e-9))


class Case(Spec):
    """Everything one simulation needs (a config's base merged with a case's overrides).

    ``sensors`` (:class:`~hybrid_impedance.sensors.SensorSpec`) is what stands
    between the plant and the controller: ideal by default.
    """

    name: str = "case"
    robot: Robot
    estimate: Perturbation | RobotModel = Perturbation()
    wall: Wall | Environment
    task: Task
    simulation: Simulation
    plant: PlantChoice = PlantChoice()
    compensator: CompensatorSpec = NoCompensation()
    sensors: SensorSpec = SensorSpec()
    seed: Seed = 0

    @field_validator("compensator", mode="before")
    @classmethod
    def _default_compensator(cls, v: Any) -> Any:
        return _default_type(v)

    @model_serializer(mode="wrap")
    def _omit_ideal_sensors(self, handler: Any) -> Any:
        return omit_defaults(handler(self), self, "sensors")  # ideal sensors: as before

    @property
    def serialisable(self) -> bool:
        """Whether every section has a YAML form (no live object in it)."""
        return isinstance(self.estimate, Perturbation) and isinstance(self.wall, Wall) \
            and isinstance(self.plant.engine, str) \
            and isinstance(self.task.motion, Motion) and isinstance(self.task.force, Ramp)

    def uncompensated_key(self) -> str:
        """The same case without compensation, as a key (its run is shared)."""
        # a live object (a user's plant factory, estimate model) counts by identity
        d = self.model_dump(mode="json", exclude={"name", "compensator"},
                            fallback=lambda v: f"<{type(v).__name__} at {id(v):#x}>")
        return json.dumps(d, sort_keys=True)


class Experiment(Spec):
    """A config file: a base case, named cases and reference numbers to compare with.

    Each case is its overrides merged on the base.

    Attributes:
        overrides: each case's overrides as given (saved as given, so a saved
            config reads like the file it came from).
    """

    name: str
    base: Case
    cases: dict[str, Case]
    overrides: dict[str, dict] = {}
    compare: dict[str, dict[str, float]] = {}
    source: Path | None = None

    @property
    def raw(self) -> dict:
        """The resolved config as a plain mapping (``config.resolved.yaml``)."""
        raw = dict(self.base.model_dump(mode="json"), cases=self.overrides,
                   compare=self.compare)
        raw["name"] = self.name
        return raw

    def hash(self) -> str:
        """SHA-256 of the resolved config (stable key order)."""
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True).encode()).hexdigest()
