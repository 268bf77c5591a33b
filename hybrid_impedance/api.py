"""The library API: a contact experiment from Python objects, run and saved like ``hic-run``.

An experiment is an arm, a surface, a task (which axes are force- or
impedance-controlled, the gains, the references), the controller's model
error and the plant's friction. :class:`ContactExperiment` holds them as plain
values, builds the checked :class:`Scenario` (IK for the start pose,
references on the control grid, controller pieces) and runs it with any
compensator. ``hic-run`` goes through the same code: a YAML case is translated
into a :class:`ContactExperiment` (``experiment.experiment_from_config``), so
the API and the CLI give the same numbers and, via :meth:`ExperimentRun.save`
and :func:`results.write_run_folder`, the same files::

    import hybrid_impedance as hi

    arm = hi.load_urdf("arm.urdf", "tool")
    wall = hi.MillsLockhorstWall(point=[0.5, 0, 0], normal=[-1, 0, 0],
                                 Ke1=1e4, Ke2=1e4, Be=100)
    exp = hi.ContactExperiment(
        robot=arm, wall=wall,
        task=hi.HybridTask(force_axes=["z"], impedance_axes=["x", "y"],
                           Md=[2.5] * 3, Kd=[250] * 3, tangent=[0, 0, 1]),
        start=hi.Pose([0.5, 0.0, 0.3]), seed_posture=[...],
        motion=hi.Line(hi.Pose([0.5, 0.0, 0.5]), duration=3.0),
        force=hi.Ramp(10.0, duration=3.0),
        estimate=hi.Perturbation(1.2), duration=3.0)
    run = exp.run_cases({"without_nn": hi.NoCompensation(), "with_nn": hi.NeuralNetwork()})
    run.save("runs/my_arm")

References are objects with a ``sample`` method (:class:`PoseReference`,
:class:`ForceReference`), so a path of any shape is a small class; the
environment is any :class:`~hybrid_impedance.environment.Environment`; the
compensator any :class:`~hybrid_impedance.compensators.Compensator`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Literal, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin
import scipy.linalg

from .compensators import (
    Compensator,
    LearningRule,
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
)
from .controller import (
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
    SingularityDamping,
)
from .environment import Environment, MillsLockhorstWall
from .errors import ConfigError, SimulationFault, TaskError
from .estimators import AccelerationSpec
from .ik import check_path_reachable, solve_ik
from .limits import JointLimits, Limits
from .metrics import compute_metrics, posture_metrics
from .model import Friction, RobotModel
from .sensors import Sensors, SensorSpec
from .simulation import INTEGRATORS, Event, Plant, SimulationResult, simulate
from .task import SampledReference, TaskSpace, frame_from_normal, pose_trajectory, ramp

Vector = Sequence[float] | np.ndarray

#: Largest h·λ on the negative real axis for which explicit RK4 / Euler are stable.
_STABILITY_LIMIT = {"rk4": 2.785, "euler": 2.0}


# --------------------------------------------------------------------------- poses, references


@dataclass(frozen=True)
class Pose:
    """A tool pose in world: position (m) and orientation.

    Give the orientation as roll-pitch-yaw angles (rad, ``R = Rz(y) Ry(p)
    Rx(r)``, Pinocchio's convention) or as a rotation matrix, or neither: a
    start pose then keeps the seed posture's orientation, an end pose the
    start's.
    """

    position: Vector
    rpy: Vector | None = None
    rotation: np.ndarray | None = None

    def __post_init__(self):
        p = np.asarray(self.position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError("pose.position", f"needs 3 finite values, got {np.ravel(p).tolist()}")
        if self.rpy is not None and self.rotation is not None:
            raise ConfigError("pose", "give rpy or rotation, not both")
        if self.rpy is not None and np.shape(self.rpy) != (3,):
            raise ConfigError("pose.rpy", f"needs 3 angles, got {np.ravel(self.rpy).tolist()}")
        if self.rotation is not None:
            R = np.asarray(self.rotation, dtype=float)
            if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                    or np.linalg.det(R) < 0:
                raise ConfigError("pose.rotation", "is not a rotation matrix")

    def R(self, default: np.ndarray) -> np.ndarray:
        """(3, 3) orientation; ``default`` when none was given."""
        if self.rotation is not None:
            return np.asarray(self.rotation, dtype=float)
        if self.rpy is not None:
            return pin.rpy.rpyToMatrix(*np.asarray(self.rpy, dtype=float))
        return np.asarray(default, dtype=float)


@runtime_checkable
class PoseReference(Protocol):
    """A tool pose over time, starting at the (solved) start pose."""

    def sample(self, t: np.ndarray, p_start: np.ndarray, R_start: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Reference on the times t (N,): p (N, 3) m, R (N, 3, 3), twist v (N, 6) and its
        derivative a (N, 6) in world axes ([linear; angular], m/s, rad/s, m/s², rad/s²)."""


@runtime_checkable
class ForceReference(Protocol):
    """The desired force of the tool on the surface, per force axis, over time."""

    def sample(self, t: np.ndarray, n_axes: int) -> np.ndarray:
        """(N, n_axes) desired force on the force axes, task frame, N (N·m on rotational axes)."""


@dataclass(frozen=True)
class Hold:
    """Stay at the start pose."""

    def sample(self, t, p_start, R_start):
        N = len(t)
        return (np.tile(p_start, (N, 1)), np.tile(R_start, (N, 1, 1)), np.zeros((N, 6)),
                np.zeros((N, 6)))


@dataclass(frozen=True)
class Line:
    """Straight line from the start pose to ``end`` (orientation along the SO(3) geodesic).

    Attributes:
        end: end pose (orientation omitted: the start's).
        duration: s.
        profile: ``cycloidal`` or ``quintic`` (zero velocity at both ends).
        start_time: s; the pose is held before and after.
    """

    end: Pose
    duration: float
    profile: Literal["cycloidal", "quintic"] = "cycloidal"
    start_time: float = 0.0

    def __post_init__(self):
        _check_profile("motion", self.duration, self.profile, self.start_time)

    def sample(self, t, p_start, R_start):
        return pose_trajectory(t, p_start, np.asarray(self.end.position, float), R_start,
                               self.end.R(R_start), self.duration, self.profile, self.start_time)


@dataclass(frozen=True)
class Ramp:
    """Force from ``start`` to ``end`` over ``duration`` (scalar or one value per force axis).

    Attributes:
        end, start: N (N·m on rotational axes).
        duration, start_time: s; held before and after.
        profile: ``cycloidal`` or ``quintic``.
    """

    end: float | Vector
    duration: float
    start: float | Vector = 0.0
    profile: Literal["cycloidal", "quintic"] = "cycloidal"
    start_time: float = 0.0

    def __post_init__(self):
        _check_profile("force", self.duration, self.profile, self.start_time)

    def sample(self, t, n_axes):
        return ramp(t, _vec(self.start, n_axes, "force.start"),
                    _vec(self.end, n_axes, "force.end"), self.duration, self.profile,
                    self.start_time)


# ------------------------------------------------------------- task, model, compensators


@dataclass(frozen=True)
class Nullspace:
    """Joint-space posture impedance in the task's null space (redundant arms).

    Attributes:
        stiffness: N·m/rad, scalar or per joint.
        damping: N·m·s/rad, scalar or per joint.
        posture: rad, one per joint; None: the start posture (solved by IK).
    """

    stiffness: float | Vector = 10.0
    damping: float | Vector = 2.0
    posture: Vector | None = None


@dataclass(frozen=True)
class HybridTask:
    """Which task axes are force- and which impedance-controlled, with their gains.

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
        tangent: (3,) world direction of the task x axis.
        frame: (R_world_task (3, 3), p_world_task (3,)) or None.
        nullspace: posture impedance for redundant arms, or None.
        singularity: damping of the task-space inverse near singularities.
    """

    force_axes: Sequence[str]
    impedance_axes: Sequence[str]
    Md: Vector
    Kd: Vector
    Bd: Vector | Literal["critical"] = "critical"
    tangent: Vector | None = None
    frame: tuple[np.ndarray, np.ndarray] | None = None
    nullspace: Nullspace | None = None
    singularity: SingularityDamping = field(default_factory=SingularityDamping)

    def gains(self) -> ImpedanceGains:
        Md, Kd = np.asarray(self.Md, dtype=float), np.asarray(self.Kd, dtype=float)
        if isinstance(self.Bd, str):
            if self.Bd != "critical":
                raise ConfigError("task.Bd", f"must be a list or 'critical', got '{self.Bd}'")
            if Md.shape != Kd.shape:
                raise ConfigError("task", f"Md has {Md.size} values, Kd {Kd.size}")
            return ImpedanceGains.critically_damped(Md, Kd)
        return ImpedanceGains(Md, np.asarray(self.Bd, dtype=float), Kd)


@dataclass(frozen=True)
class Perturbation:
    """The controller's model: the plant's inertial parameters scaled per body.

    Each factor is a scalar or one per joint body; mass, centre-of-mass vector
    and rotational inertia are scaled (the paper's "20 % in all the terms" is
    ``Perturbation(1.2, 1.2, 1.2)``). ``Perturbation()`` is a perfect model.
    """

    mass_scale: float | Vector = 1.0
    com_scale: float | Vector = 1.0
    inertia_scale: float | Vector = 1.0

    @classmethod
    def uniform(cls, scale: float) -> Perturbation:
        """Every inertial term times ``scale``."""
        return cls(scale, scale, scale)


@dataclass(frozen=True)
class NoCompensation:
    """Φ = 0: the plain hybrid impedance controller."""


@dataclass(frozen=True)
class NeuralNetwork:
    """The paper's network (§4.2) with backpropagation on ε (eq 22–26).

    Attributes:
        hidden: log-sigmoid neurons.
        eta, alpha: learning rate η and momentum α.
        init: ``offline`` (trained on the uncompensated run of the same
            experiment, ``epochs`` passes), ``random`` (seeded, σ = ``scale``)
            or ``file`` (an ``.npz`` written by an earlier run).
        epochs, seed, scale, file: see ``init``.
        learning: the on-line update rule (default the paper's backpropagation;
            :class:`~hybrid_impedance.compensators.LearningRule` for the bounded ones).
    """

    hidden: int = 10
    eta: float = 0.08
    alpha: float = 0.8
    init: Literal["offline", "random", "file"] = "offline"
    epochs: int = 20
    seed: int = 0
    scale: float = 0.1
    file: str | None = None
    learning: LearningRule = LearningRule()

    def __post_init__(self):
        if not isinstance(self.learning, LearningRule):
            raise ConfigError("compensator.learning", "must be a LearningRule, got "
                              f"{type(self.learning).__name__}")
        if self.init not in ("offline", "random", "file"):
            raise ConfigError("compensator.init.method", f"must be offline, random or file, "
                              f"got '{self.init}'")
        if self.init == "file" and not self.file:
            raise ConfigError("compensator.init.file", "init 'file' needs a weights file")
        if not (self.hidden >= 1 and self.epochs >= 1 and self.eta > 0 and self.scale > 0
                and 0 <= self.alpha < 1 and self.seed >= 0):
            raise ConfigError("compensator", "need hidden >= 1, epochs >= 1, eta > 0, "
                              f"scale > 0, 0 <= alpha < 1 and seed >= 0, got {self}")
        self.learning.check_leakage(self.eta, self.alpha)


CompensatorSpec = NoCompensation | NeuralNetwork | Compensator


# --------------------------------------------------------------------------- built objects


@dataclass
class Scenario:
    """Everything one closed-loop run needs, built and checked."""

    robot: RobotModel
    estimate: RobotModel
    plant: Plant
    wall: Environment
    task: TaskSpace
    gains: ImpedanceGains
    reference: SampledReference
    q0: np.ndarray
    dt: float
    nullspace: NullspaceGains | None
    damping: SingularityDamping
    substeps: int
    integrator: str
    limits: JointLimits
    eps_tolerance: float = 0.1
    sensors: SensorSpec = field(default_factory=SensorSpec)
    acceleration: AccelerationSpec = field(default_factory=AccelerationSpec)

    def controller(self, compensator: Compensator) -> HybridImpedanceController:
        return HybridImpedanceController(self.estimate, self.task, self.gains, compensator,
                                         self.dt, nullspace=self.nullspace, damping=self.damping,
                                         acceleration=self.acceleration.build(self.dt))

    def run(self, compensator: Compensator) -> SimulationResult:
        return simulate(self.plant, self.controller(compensator), self.reference, self.q0,
                        substeps=self.substeps, integrator=self.integrator,
                        limits=self.limits,
                        sensors=Sensors(self.sensors, self.robot.n, self.dt))

    def metrics(self, result: SimulationResult) -> dict:
        """The metrics of a run of this scenario (``metrics.json``'s per-case record).

        :func:`~hybrid_impedance.metrics.compute_metrics`, plus, when the task
        leaves joint-space freedom (m < n), the null-space posture drift of
        :func:`~hybrid_impedance.metrics.posture_metrics` relative to the
        posture impedance's posture (or the start posture without one).
        """
        out = compute_metrics(result, self.eps_tolerance)
        if self.task.m < self.robot.n:
            posture = self.nullspace.q_posture if self.nullspace is not None else self.q0
            out.update(posture_metrics(result, self.robot, self.task, posture))
        return out


@dataclass
class CaseRun:
    """One case's outcome: logs, metrics and, for the network, its weights.

    Attributes:
        name: case name.
        scenario: what was run.
        result: the logs.
        metrics: scalar figures of merit (``metrics.json``).
        weights_initial, weights_final: the network's weights (None otherwise).
        training_losses: off-line training loss per epoch.
        config: the validated YAML case, when the run came from a config.
        seed: the seed of the case's random numbers (None when none were drawn).
    """

    name: str
    scenario: Scenario
    result: SimulationResult
    metrics: dict
    weights_initial: NetworkWeights | None = None
    weights_final: NetworkWeights | None = None
    training_losses: list[float] = field(default_factory=list)
    config: object | None = None
    seed: int | None = None


# --------------------------------------------------------------------------- the experiment


@dataclass(frozen=True, eq=False)
class ContactExperiment:
    """An arm pressing on a surface under hybrid impedance control, as plain values.

    Attributes:
        robot: the true arm (the plant).
        wall: what the tool touches (the task frame is attached to it unless
            ``task.frame`` is given).
        task: axes, gains, posture impedance, singularity damping.
        start: start pose of the tool, solved by IK from ``seed_posture``.
        seed_posture: (n,) joint seed for the IK (picks the branch).
        duration: simulated time, s.
        motion: pose reference (default: hold the start pose).
        force: desired force on the force axes (default: zero).
        estimate: the controller's model: a :class:`Perturbation` of the
            plant or any :class:`RobotModel` with the same joints.
        friction: the plant's joint friction (the controller does not know it).
        control_period: s.
        integration_step: s, a whole fraction of the period (default: the period).
        integrator: ``rk4`` or ``euler``.
        torque_limit: ``none``, ``saturate`` (clip the command at the torque
            limit and count) or ``stop`` (a ``torque_limit`` fault).
        limits: the bounds checked every control cycle (:class:`Limits`:
            torque limit, velocity factor, position margin, divergence factor,
            defaulting from the URDF).
        eps_tolerance: threshold of the ε settling-time metric, m/s².
        start_on_wall: require the start pose to lie on the surface (within 1 µm).
        standoff: start the tool this far (m) in front of ``start`` along the
            wall's outward normal (``start`` itself lies on the wall).
        check_reachable: refuse a pose reference that leaves the workspace (IK
            at 20 points of it); off to study what happens beyond reach.
        name: run-folder name.
        sensors: encoders, wrist F/T sensor and delay between the plant and
            the controller (default: ideal).
        acceleration: the estimator of the task acceleration in ε (default:
            the ideal oracle).
    """

    robot: RobotModel
    wall: Environment
    task: HybridTask
    start: Pose
    seed_posture: Vector
    duration: float
    motion: PoseReference = field(default_factory=Hold)
    force: ForceReference | None = None
    estimate: Perturbation | RobotModel = field(default_factory=Perturbation)
    friction: Friction | None = None
    control_period: float = 1e-3
    integration_step: float | None = None
    integrator: Literal["rk4", "euler"] = "rk4"
    torque_limit: Literal["none", "saturate", "stop"] = "none"
    limits: Limits = field(default_factory=Limits)
    eps_tolerance: float = 0.1
    start_on_wall: bool = True
    standoff: float = 0.0
    check_reachable: bool = True
    name: str = "experiment"
    sensors: SensorSpec = field(default_factory=SensorSpec)
    acceleration: AccelerationSpec = field(default_factory=AccelerationSpec)

    # ---- building

    def scenario(self) -> Scenario:
        """The checked scenario (built once, then cached).

        Raises:
            ConfigError: inconsistent sizes or settings (named).
            ReachabilityError: the start pose cannot be reached from the seed.
            TaskError: the start pose is not on the wall.
        """
        cached = self.__dict__.get("_scenario")
        if cached is None:
            cached = _build(self)
            object.__setattr__(self, "_scenario", cached)
        return cached

    def baseline(self) -> SimulationResult:
        """The run without compensation (cached; the off-line network trains on it)."""
        cached = self.__dict__.get("_baseline")
        if cached is None:
            cached = self.scenario().run(NoCompensator(self.scenario().task.m))
            object.__setattr__(self, "_baseline", cached)
        return cached

    # ---- running

    def run(self, compensator: CompensatorSpec | None = None, *, name: str = "case",
            baseline: Callable[[], SimulationResult] | None = None) -> CaseRun:
        """Run one case.

        Args:
            compensator: :class:`NoCompensation` (default), :class:`NeuralNetwork`
                or any :class:`Compensator` instance (reset at the start).
            name: case name.
            baseline: returns the uncompensated run to reuse (default:
                :meth:`baseline`).
        """
        spec = NoCompensation() if compensator is None else compensator
        sc = self.scenario()
        baseline = baseline or self.baseline
        comp, w0, losses = make_compensator(spec, sc.task.m, baseline)
        if isinstance(spec, NoCompensation):
            result = baseline()
        elif w0 is not None and not all(np.all(np.isfinite(a)) for a in (w0.W1, w0.B1, w0.W2,
                                                                           w0.B2)):
            # The off-line stage diverged: a fault of this case, with no samples.
            first = f"{losses[0]:.4g}" if losses else "?"
            fault = SimulationFault(
                "training_diverged", 0.0, f"the network's off-line training diverged (loss "
                f"{first} in the first epoch, {losses[-1] if losses else '?'} in the last); "
                "lower compensator.eta or compensator.init.scale", {"losses": losses})
            result = replace(baseline().truncated(0), completed=False, fault=fault,
                             events=[Event(0.0, fault.kind, fault.values)])
        else:
            result = sc.run(comp)
        w1 = comp.w.copy() if isinstance(comp, NeuralCompensator) else None
        seed = spec.seed if isinstance(spec, NeuralNetwork) and spec.init != "file" else None
        return CaseRun(name, sc, result, sc.metrics(result), w0, w1, losses, seed=seed)

    def run_cases(self, cases: Mapping[str, CompensatorSpec], *,
                  compare: Mapping[str, Mapping[str, float]] | None = None) -> ExperimentRun:
        """Run several compensators on this experiment, in order.

        The uncompensated run is simulated once and shared (it is the
        without-compensation case and the off-line network's training data).

        Args:
            cases: case name → compensator.
            compare: reference numbers printed beside the results.
        """
        if not cases:
            raise ConfigError("cases", "no case to run")
        runs = {name: self.run(spec, name=name) for name, spec in cases.items()}
        config = self.to_config(cases, compare)
        return ExperimentRun(self.name, runs, config, dict(compare or {}))

    # ---- as a hic-run config

    def to_config(self, cases: Mapping[str, CompensatorSpec],
                  compare: Mapping | None = None) -> dict | None:
        """The equivalent ``hic-run`` config (a mapping, as YAML would load), or None.

        None when a part has no YAML form: a custom reference, environment,
        compensator or estimate model, an explicit task frame, or a robot not
        loaded from a file.
        """
        src, w, tk = self.robot.source, self.wall, self.task
        if src is None or type(w) is not MillsLockhorstWall or tk.frame is not None \
                or not isinstance(self.estimate, Perturbation) \
                or not isinstance(self.motion, Hold | Line) \
                or not (self.force is None or isinstance(self.force, Ramp)):
            return None
        comp = {}
        for name, spec in cases.items():
            c = _compensator_config(spec)
            if c is None:
                return None
            comp[name] = {"compensator": c}
        fr = self.friction or Friction.none(self.robot.n)
        robot = {"urdf": str(src.path), "tool_frame": self.robot.tool_frame,
                 "package_dirs": [str(p) for p in src.package_dirs],
                 "locked_joints": list(src.locked_joints),
                 "q_lock": list(src.q_lock) if src.q_lock else None,
                 "friction": {"viscous": _plain(fr.viscous), "coulomb": _plain(fr.coulomb),
                              "smoothing_velocity": float(fr.smoothing_velocity)}}
        est = self.estimate
        start = dict(_pose_config(self.start), standoff=float(self.standoff))
        if isinstance(self.motion, Hold):  # hold where the tool starts, standoff included
            held = Pose(np.asarray(self.start.position, float)
                        + float(self.standoff) * np.asarray(w.normal, float),
                        self.start.rpy, self.start.rotation)
            motion = {"end": _pose_config(held), "duration": float(self.duration)}
        else:
            motion = {"end": _pose_config(self.motion.end), "duration": float(self.motion.duration),
                      "profile": self.motion.profile, "start_time": float(self.motion.start_time)}
        motion["check_reachable"] = bool(self.check_reachable)
        f = self.force or Ramp(0.0, self.duration)
        task = {"force_axes": list(tk.force_axes), "impedance_axes": list(tk.impedance_axes),
                "Md": _plain(tk.Md), "Kd": _plain(tk.Kd),
                "Bd": tk.Bd if isinstance(tk.Bd, str) else _plain(tk.Bd),
                "start": start, "seed_posture": _plain(self.seed_posture), "motion": motion,
                "force": {"start": _plain(f.start), "end": _plain(f.end),
                          "duration": float(f.duration), "profile": f.profile,
                          "start_time": float(f.start_time)},
                "singularity": {"sigma_threshold": tk.singularity.sigma_threshold,
                                "max_damping": tk.singularity.max_damping}}
        if tk.nullspace is not None:
            ns = tk.nullspace
            task["nullspace"] = {"stiffness": _plain(ns.stiffness), "damping": _plain(ns.damping),
                                 "posture": None if ns.posture is None else _plain(ns.posture)}
        return {
            "name": self.name,
            "robot": robot,
            "estimate": {"mass_scale": _plain(est.mass_scale), "com_scale": _plain(est.com_scale),
                         "inertia_scale": _plain(est.inertia_scale)},
            "wall": {"point": _plain(w.point), "normal": _plain(w.normal),
                     "tangent": None if tk.tangent is None else _plain(tk.tangent),
                     "Ke1": float(w.Ke1), "Ke2": float(w.Ke2), "Be": float(w.Be)},
            "task": task,
            "simulation": {"duration": float(self.duration),
                           "control_period": float(self.control_period),
                           "integration_step": None if self.integration_step is None
                           else float(self.integration_step),
                           "integrator": self.integrator, "torque_limit": self.torque_limit,
                           "limits": {
                               "torque": None if self.limits.torque is None
                               else _plain(self.limits.torque),
                               "velocity_factor": self.limits.velocity_factor,
                               "position_margin": self.limits.position_margin,
                               "torque_divergence_factor":
                                   self.limits.torque_divergence_factor},
                           "eps_tolerance": float(self.eps_tolerance)},
            **_sensors_config(self.sensors, self.acceleration),
            "compensator": {"type": "none"},
            "cases": comp,
            "compare": {k: dict(v) for k, v in (compare or {}).items()},
        }


@dataclass
class ExperimentRun:
    """The cases of one experiment, run: what ``hic-run`` prints and writes.

    Attributes:
        name: experiment (run-folder) name.
        cases: case name → :class:`CaseRun`.
        config: the equivalent ``hic-run`` config mapping, or None.
        compare: reference numbers per case, printed beside the results.
    """

    name: str
    cases: dict[str, CaseRun]
    config: dict | None = None
    compare: dict = field(default_factory=dict)

    @property
    def metrics(self) -> dict[str, dict]:
        """Case name → metrics."""
        return {name: r.metrics for name, r in self.cases.items()}

    def table(self) -> str:
        """The SSE table ``hic-run`` prints."""
        from .results import sse_table

        return sse_table(self.metrics, self.compare)

    def save(self, out, *, figures: bool = True, force: bool = False):
        """Write the run folder ``hic-run`` writes (CSV logs, metrics.json, weights,
        events, figures and, when the experiment has a YAML form,
        ``config.resolved.yaml`` that ``hic-run`` repeats exactly). Returns its path."""
        from .results import write_run_folder

        resolved = sha = None
        seed = None
        if self.config is not None:
            from .config import dump_resolved, parse_config

            cfg = parse_config(self.config, name=self.name)
            resolved, sha, seed = dump_resolved(cfg), cfg.hash(), cfg.base.seed
        return write_run_folder(out, self.cases, name=self.name, config_yaml=resolved,
                                config_sha256=sha, seed=seed, compare=self.compare,
                                figures=figures, force=force)


# --------------------------------------------------------------------------- helpers


def make_compensator(spec: CompensatorSpec, m: int,
                     baseline: Callable[[], SimulationResult]):
    """(compensator, initial weights, off-line losses) for a spec and task dimension m.

    The paper's network has 3m inputs and m outputs. ``offline`` pattern
    learning runs on the uncompensated run (there Φ = 0, so ε = Ψ).
    """
    if isinstance(spec, Compensator):
        if spec.m != m:
            raise ConfigError("compensator", f"compensator has {spec.m} outputs, the task "
                              f"has {m} axes")
        w0 = spec.initial_weights.copy() if isinstance(spec, NeuralCompensator) else None
        return spec, w0, []
    if isinstance(spec, NoCompensation):
        return NoCompensator(m), None, []
    if not isinstance(spec, NeuralNetwork):
        raise ConfigError("compensator", f"unknown compensator {spec!r}")
    rng = np.random.default_rng(spec.seed)
    if spec.init == "file":
        weights = load_weights(spec, m)
        return NeuralCompensator(weights, spec.eta, spec.alpha, spec.learning), weights, []
    nn = NeuralCompensator(NetworkWeights.random(m, spec.hidden, rng, spec.scale),
                           spec.eta, spec.alpha, spec.learning)
    losses: list[float] = []
    if spec.init == "offline":
        base = baseline()
        ok = np.all(np.isfinite(base.eps), axis=1) & np.all(np.isfinite(base.x_t), axis=1)
        if ok.any():  # a baseline stopped by a fault at its start leaves nothing to fit
            losses = nn.fit(network_inputs(base.x_t)[ok], base.eps[ok], spec.epochs,
                            rng).tolist()
    return nn, nn.initial_weights.copy(), losses


def load_weights(spec: NeuralNetwork, m: int) -> NetworkWeights:
    """The weights file of a ``NeuralNetwork(init="file")``, checked against m and hidden.

    Raises:
        ConfigError: on ``compensator.init.file``: missing, unreadable, wrong shapes.
    """
    try:
        return NetworkWeights.load(spec.file, m=m, hidden=spec.hidden)
    except ConfigError as exc:
        raise ConfigError("compensator.init.file",
                          str(exc).removeprefix("weights: ")) from None


def network_inputs(x_t: np.ndarray) -> np.ndarray:
    """(N, 3m) inputs [x_t(t), x_t(t−1), x_t(t−2)] from a logged (N, m) x_t, held at the start."""
    prev1 = np.vstack([x_t[:1], x_t[:-1]])
    prev2 = np.vstack([x_t[:1], prev1[:-1]])
    return np.hstack([x_t, prev1, prev2])


def check_integration_step(robot: RobotModel, friction: Friction, q: np.ndarray, h: float,
                           integrator: str) -> None:
    """Refuse a fixed step on which the explicit integrator is unstable through friction.

    Near zero velocity the friction d(q̇) = b q̇ + f_c tanh(q̇/v_s) acts as a
    damper of slope C = diag(b + f_c/v_s); with the inertia M(q) its fastest
    mode decays at λ = the largest generalized eigenvalue of (C, M). RK4 is
    stable for h λ < 2.785 and explicit Euler for h λ < 2; beyond, a light
    distal joint chatters in a numerical limit cycle instead of sticking.
    Checked at the start posture.

    Raises:
        ConfigError: on ``simulation.integration_step``, with the longest stable step.
    """
    slope = np.asarray(friction.viscous, float) + np.asarray(friction.coulomb, float) \
        / friction.smoothing_velocity
    slope = np.broadcast_to(slope, (robot.n,))
    if not np.any(slope > 0):
        return
    M = robot.state(q, np.zeros(robot.n)).M
    lam = float(scipy.linalg.eigh(np.diag(slope), M, eigvals_only=True)[-1])
    limit = _STABILITY_LIMIT[integrator]
    if h * lam > limit:
        raise ConfigError(
            "simulation.integration_step",
            f"{h:.3g} s is too long for explicit {integrator}: near zero velocity the plant "
            f"friction (slope b + f_c/v_s) on this arm's inertia decays in {1e3 / lam:.3g} ms, "
            f"stable only for steps <= {limit / lam:.3g} s; use a shorter integration_step "
            "or a larger robot.friction.smoothing_velocity")


def _build(exp: ContactExperiment) -> Scenario:
    robot, n, tk = exp.robot, exp.robot.n, exp.task
    friction = exp.friction or Friction.none(n)
    friction = Friction(_vec(friction.viscous, n, "robot.friction.viscous"),
                        _vec(friction.coulomb, n, "robot.friction.coulomb"),
                        float(friction.smoothing_velocity))
    if isinstance(exp.estimate, RobotModel):
        estimate = exp.estimate
        if estimate.n != n:
            raise ConfigError("estimate", f"the estimate has {estimate.n} joints, the arm {n}")
    else:
        es = exp.estimate
        try:
            estimate = robot.perturbed(_vec(es.mass_scale, n, "estimate.mass_scale"),
                                       _vec(es.com_scale, n, "estimate.com_scale"),
                                       _vec(es.inertia_scale, n, "estimate.inertia_scale"))
        except ValueError as exc:
            raise ConfigError("estimate", str(exc)) from None
    wall = exp.wall
    if tk.frame is not None:
        R_wt, p_wt = (np.asarray(a, dtype=float) for a in tk.frame)
    elif hasattr(wall, "normal") and hasattr(wall, "point"):
        R_wt, p_wt = frame_from_normal(wall.normal, tk.tangent), np.asarray(wall.point, float)
    else:
        raise ConfigError("task.frame", f"{type(wall).__name__} is not a plane: give the task "
                          "frame (R_world_task, p_world_task)")
    task = TaskSpace(R_wt, p_wt, tuple(tk.force_axes), tuple(tk.impedance_axes))
    if task.m > n:
        raise ConfigError("task", f"{task.m} task axes {list(task.axes)} but the arm "
                          f"'{robot.model.name}' has only {n} joints")
    gains = tk.gains()
    if gains.Md.shape != (task.m,):
        raise ConfigError("task.Md", f"{gains.Md.size} gains for {task.m} task axes "
                          f"{list(task.axes)}")

    seed = np.asarray(exp.seed_posture, dtype=float)
    if seed.shape != (n,):
        raise ConfigError("task.seed_posture", f"needs {n} joint values, got {seed.size}")
    R_start = exp.start.R(robot.tool_pose(seed).rotation)
    p_start = np.asarray(exp.start.position, dtype=float)
    standoff = float(exp.standoff)
    if not standoff >= 0 or not np.isfinite(standoff):
        raise ConfigError("task.start.standoff", f"must be >= 0 m, got {exp.standoff}")
    if standoff:
        if not hasattr(wall, "normal"):
            raise ConfigError("task.start.standoff", f"{type(wall).__name__} has no normal "
                              "to stand off along")
        # The tool starts `standoff` in front of the wall point task.start.position.
        p_start = p_start + standoff * np.asarray(wall.normal, dtype=float)
    q0 = solve_ik(robot, task, p_start, R_start, seed)
    T0 = robot.tool_pose(q0)
    if exp.start.rpy is None and exp.start.rotation is None:
        R_start = T0.rotation
    if exp.start_on_wall and hasattr(wall, "penetration"):
        depth = wall.penetration(T0.translation)
        if abs(depth + standoff) > 1e-6:
            where = (f"{abs(depth) * 1e3:.3f} mm {'behind' if depth > 0 else 'in front of'} "
                     "the wall")
            if standoff:
                raise TaskError(f"task.start: the tool starts {where}, not "
                                f"{standoff * 1e3:.3f} mm in front of it (task.start.standoff); "
                                "task.start.position must lie on the wall surface")
            raise TaskError(f"task.start: the tool starts {where}; task.start.position must "
                            "lie on the wall surface (task.start.standoff starts it off the "
                            "wall)")

    dt = float(exp.control_period)
    if not dt > 0 or not exp.duration >= dt:
        raise ConfigError("simulation", f"need control_period > 0 and duration >= it, got "
                          f"{exp.control_period}, {exp.duration}")
    h = exp.integration_step or dt
    substeps = max(1, round(dt / h))
    if abs(dt / h - substeps) > 1e-6:
        raise ConfigError("simulation.integration_step", f"control_period {dt} is not a whole "
                          f"multiple of integration_step {h}")
    if exp.integrator not in INTEGRATORS:
        raise ConfigError("simulation.integrator", f"unknown integrator '{exp.integrator}'; "
                          f"valid: {', '.join(INTEGRATORS)}")
    check_integration_step(robot, friction, q0, dt / substeps, exp.integrator)
    t = np.arange(int(np.floor(exp.duration / dt + 1e-9))) * dt
    p, R, v, a = exp.motion.sample(t, p_start, R_start)
    nf = len(task.force_axes)
    f_d = np.zeros((len(t), task.m))
    if nf and exp.force is not None:
        f_d[:, :nf] = exp.force.sample(t, nf)
    reference = SampledReference(t, p, R, v, a, f_d)
    # The whole reference path, not only its start, must be reachable.
    if exp.check_reachable:
        check_path_reachable(robot, task, p, R, q0, key="task.motion", t=t)

    nullspace = None
    if tk.nullspace is not None:
        ns = tk.nullspace
        posture = q0 if ns.posture is None else _vec(ns.posture, n, "task.nullspace.posture")
        nullspace = NullspaceGains(posture, _vec(ns.stiffness, n, "task.nullspace.stiffness"),
                                   _vec(ns.damping, n, "task.nullspace.damping"))
    if exp.torque_limit not in ("none", "saturate", "stop"):
        raise ConfigError("simulation.torque_limit", f"must be 'none', 'saturate' or 'stop', "
                          f"got '{exp.torque_limit}'")
    lim = exp.limits
    if lim.torque is not None:
        lim = replace(lim, torque=_vec(lim.torque, n, "simulation.limits.torque"))
    limits = lim.joint_limits(robot, exp.torque_limit)
    plant = Plant(robot, friction, wall)
    exp.sensors.check(dt)          # a cut-off below Nyquist
    exp.acceleration.build(dt)     # its settings, before anything runs
    return Scenario(robot, estimate, plant, wall, task, gains, reference, q0, dt, nullspace,
                    tk.singularity, substeps, exp.integrator, limits,
                    float(exp.eps_tolerance), exp.sensors, exp.acceleration)


def _check_profile(key: str, duration, profile: str, start_time) -> None:
    if not duration > 0 or not start_time >= 0:
        raise ConfigError(f"{key}.duration", f"needs duration > 0 and start_time >= 0, got "
                          f"{duration}, {start_time}")
    if profile not in ("cycloidal", "quintic"):
        raise ConfigError(f"{key}.profile", f"must be cycloidal or quintic, got '{profile}'")


def _vec(v, n: int, key: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.shape != (n,):
        raise ConfigError(key, f"needs 1 or {n} values, got {a.size}")
    return a


def _plain(v):
    """A YAML-friendly float or list of floats."""
    a = np.asarray(v, dtype=float)
    return float(a) if a.ndim == 0 else a.tolist()


def _pose_config(p: Pose) -> dict:
    rpy = p.rpy
    if p.rotation is not None:
        rpy = pin.rpy.matrixToRpy(np.asarray(p.rotation, dtype=float))
    return {"position": _plain(p.position), "rpy": None if rpy is None else _plain(rpy)}


def _compensator_config(spec) -> dict | None:
    if isinstance(spec, NoCompensation):
        return {"type": "none"}
    if isinstance(spec, NeuralNetwork):
        return {"type": "nn", "hidden": spec.hidden, "eta": spec.eta, "alpha": spec.alpha,
                "init": {"method": spec.init, "epochs": spec.epochs, "seed": spec.seed,
                         "scale": spec.scale, "file": spec.file},
                "learning": asdict(spec.learning)}
    return None



def _sensors_config(sp: SensorSpec, acc: AccelerationSpec) -> dict:
    """The ``sensors`` section of a config ({} when ideal with the ideal estimator)."""
    if sp == SensorSpec(seed=sp.seed) and acc == AccelerationSpec():
        return {}
    e, f = sp.encoder, sp.force
    return {"sensors": {
        "encoder": {"counts_per_rev": e.counts_per_rev, "velocity": e.velocity,
                    "velocity_noise": float(e.velocity_noise)},
        "force": {"noise": float(f.noise), "torque_noise": float(f.torque_noise),
                  "bias": list(f.bias), "filter": f.filter,
                  "cutoff": None if f.cutoff is None else float(f.cutoff), "order": f.order},
        "delay": sp.delay,
        "acceleration": {k: getattr(acc, k) for k in AccelerationSpec.__dataclass_fields__}},
        "seed": sp.seed}
