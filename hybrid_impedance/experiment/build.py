"""The one builder: a :class:`~hybrid_impedance.schema.Case` into a checked :class:`BuiltCase`.

IK for the start pose, references on the control grid, the perturbed model,
the controller pieces, the limits; every size that depends on the arm is
checked here, the only place that knows it. Errors name the case's key.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..control.compensators import Compensator
from ..control.controller import (
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
    SingularityDamping,
)
from ..control.estimators import AccelerationEstimator, AccelerationSpec
from ..control.ik import check_path_reachable, solve_ik
from ..control.passivity import PassivityLayers, task_energy
from ..control.task import SampledReference, TaskSpace, frame_from_normal
from ..errors import ConfigError, ParameterError, ReachabilityError, TaskError
from ..plants import Plant, check_integration_step
from ..plants.actuation import ActuationSpec
from ..plants.environments import Environment
from ..registry import (
    ENVIRONMENTS,
    ESTIMATORS,
    PLANTS,
    SENSORS,
    EnvironmentContext,
    EstimatorContext,
    PlantContext,
    SensorContext,
)
from ..robot.model import Friction, RobotModel
from ..schema import Case, ControllerSpec, per_axis
from ..schema.references import hold
from ..simulation.events import Event
from ..simulation.limits import JointLimits
from ..simulation.loop import SimulationResult, simulate
from ..simulation.metrics import compute_metrics, posture_metrics
from ..simulation.payload import ScheduledPayload, check_plant_takes
from ..simulation.sensors import SensorSpec


@dataclass
class BuiltCase:
    """Everything one closed-loop run needs, built and checked."""

    robot: RobotModel
    estimate: RobotModel
    plant: Plant
    environment: Environment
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
    #: the ``sensors`` section (a registered one), its seed resolved (the case's when it
    #: names none); its ``acceleration``, if it has one, chooses ε's estimator
    sensors: Any = SensorSpec()
    #: the ``payload`` section as the loop takes it (None: no payload)
    payload: ScheduledPayload | None = None
    #: the ``controller`` section: the passivity layers (both off by default)
    layers: ControllerSpec = ControllerSpec()

    def controller(self, compensator: Compensator) -> HybridImpedanceController:
        """The hybrid impedance controller of this built case with Φ = ``compensator``.

        Its acceleration estimator is :meth:`acceleration_estimator`'s; its passivity
        layers are the ``controller`` section's (None when both are off).
        """
        ly = self.layers
        layers = PassivityLayers(ly.passivity, ly.guard, self.task.force_mask, self.gains.Md,
                                 self.gains.Bd, self.gains.Kd, self.dt) if ly.on else None
        return HybridImpedanceController(self.estimate, self.task, self.gains, compensator,
                                         self.dt, nullspace=self.nullspace, damping=self.damping,
                                         acceleration=self.acceleration_estimator(),
                                         layers=layers)

    def acceleration_estimator(self) -> AccelerationEstimator:
        """A fresh estimator of the sensors section's choice (ε's, and a compensator's).

        Its ``estimator`` for the built-in sensors (never the ideal oracle with a
        non-ideal sensor unless asked for), else its ``acceleration``, built by
        its registered factory (:data:`~hybrid_impedance.registry.ESTIMATORS`).
        """
        return ESTIMATORS.build(self.estimator_spec(), EstimatorContext(self.dt))

    def estimator_spec(self) -> Any:
        """The section of the acceleration estimator the sensors choose (see :meth:`controller`)."""
        sp = self.sensors
        return sp.estimator if isinstance(sp, SensorSpec) \
            else getattr(sp, "acceleration", None) or AccelerationSpec()

    def compensator_acceleration(self) -> Callable[[], AccelerationEstimator] | None:
        """What a compensator that needs an acceleration estimates it with: ε's estimator.

        None when that is the ideal oracle (ideal sensors): the compensator's own
        difference of the measured velocity is then the same estimate, and its
        compiled form stays available.
        """
        spec = self.estimator_spec()
        if isinstance(spec, AccelerationSpec) and spec.estimator == "ideal":
            return None
        return self.acceleration_estimator

    def run(self, compensator: Compensator) -> SimulationResult:
        """Simulate the closed loop with ``compensator``.

        The sensors are built from :attr:`sensors` by their registered factory
        (:data:`~hybrid_impedance.registry.SENSORS`).
        """
        sensors = SENSORS.build(self.sensors, SensorContext(self.robot.n, self.dt))
        controller = self.controller(compensator)
        result = simulate(self.plant, controller, self.reference, self.q0,
                          limits=self.limits, sensors=sensors, payload=self.payload)
        if controller.layers is not None:  # the layers' events among the run's, by time
            result.events = sorted(result.events + [
                Event(e.t, e.kind, e.values) for e in controller.layers.events
                if e.t < len(result) * self.dt], key=lambda e: e.t)
        return result

    def metrics(self, result: SimulationResult) -> dict:
        """The metrics of a run of this built case (``metrics.json``'s per-case record).

        :func:`~hybrid_impedance.simulation.metrics.compute_metrics`, plus, when the task
        leaves joint-space freedom (m < n), the null-space posture drift of
        :func:`~hybrid_impedance.simulation.metrics.posture_metrics` relative to the
        posture impedance's posture (or the start posture without one); with the
        energy tank on, ``tank_bound``: its bound, J (the task's energy unless given).
        """
        out = compute_metrics(result, self.eps_tolerance)
        if self.task.m < self.robot.n:
            posture = self.nullspace.q_posture if self.nullspace is not None else self.q0
            out.update(posture_metrics(result, self.robot, self.task, posture))
        if self.layers.passivity is not None:
            out["tank_bound"] = self.layers.passivity.bound
        return out



# --------------------------------------------------------------------------- the robot cache

_ROBOTS: dict = {}


def load_robot(robot) -> RobotModel:
    """The arm a :class:`~hybrid_impedance.schema.Robot` section names, loaded once.

    One cache per process, keyed by the section without its friction and by
    the URDF's modification time; a section made of a loaded arm
    (``Robot.of(model)``) gives that arm.
    """
    if robot.model is not None:
        return robot.model
    try:
        stamp = os.stat(robot.urdf).st_mtime_ns
    except OSError:
        stamp = None
    key = (robot.model_dump_json(exclude={"friction"}), stamp)
    if key not in _ROBOTS:
        _ROBOTS[key] = robot.load()
    return _ROBOTS[key]


# --------------------------------------------------------------------------- the builder


def _estimate(case: Case, robot: RobotModel) -> RobotModel:
    n, es = robot.n, case.estimate
    if isinstance(es, RobotModel):
        if es.n != n:
            raise ConfigError("estimate", f"the estimate has {es.n} joints, the arm {n}")
        return es
    try:
        return robot.perturbed(per_axis(es.mass_scale, n, "estimate.mass_scale"),
                               per_axis(es.com_scale, n, "estimate.com_scale"),
                               per_axis(es.inertia_scale, n, "estimate.inertia_scale"))
    except ValueError as exc:
        raise ConfigError("estimate", str(exc)) from None


def _task_space(case: Case, wall: Environment, n: int) -> TaskSpace:
    tk = case.task
    tangent = getattr(case.wall, "tangent", None)  # a section's (an environment object has none)
    if tk.frame is not None:
        R_wt = np.asarray(tk.frame.rotation, dtype=float)
        p_wt = np.asarray(tk.frame.position, dtype=float)
    elif hasattr(wall, "normal") and hasattr(wall, "point"):
        R_wt, p_wt = frame_from_normal(wall.normal, tangent), np.asarray(wall.point, float)
    else:
        raise ConfigError("task.frame", f"{type(wall).__name__} is not a plane: give the task "
                          "frame (R_world_task, p_world_task)")
    task = TaskSpace(R_wt, p_wt, tuple(tk.force_axes), tuple(tk.impedance_axes))
    if task.m > n:
        raise ConfigError("task", f"{task.m} task axes {list(task.axes)} but the arm has "
                          f"only {n} joints")
    return task


def _start(case: Case, robot: RobotModel, task: TaskSpace, wall: Environment):
    """(q0, p_start, R_start): the start posture solved by IK, the start pose."""
    st = case.task.start
    seed = np.asarray(case.task.seed_posture, dtype=float)
    if seed.shape != (robot.n,):
        raise ConfigError("task.seed_posture", f"needs {robot.n} joint values, got {seed.size}")
    R_start = st.R(robot.tool_pose(robot.configuration(seed)).rotation)
    p_start = np.asarray(st.position, dtype=float)
    standoff = float(st.standoff)
    if standoff:
        if not hasattr(wall, "normal"):
            raise ConfigError("task.start.standoff", f"{type(wall).__name__} has no normal "
                              "to stand off along")
        # The tool starts `standoff` in front of the wall point task.start.position.
        p_start = p_start + standoff * np.asarray(wall.normal, dtype=float)
    try:
        q0 = solve_ik(robot, task, p_start, R_start, seed)
    except ReachabilityError as exc:  # the message names the key it came from
        exc.args = (f"task.start: {exc}",)
        raise
    T0 = robot.tool_pose(q0)
    if not st.oriented:
        R_start = T0.rotation
    if st.on_wall and hasattr(wall, "penetration"):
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
                            "wall; task.start.on_wall: false skips the check)")
    return q0, p_start, R_start


def _reference(case: Case, robot, task, q0, p_start, R_start) -> SampledReference:
    sim = case.simulation
    t = np.arange(sim.n_samples) * sim.control_period
    motion, force = case.task.motion, case.task.force
    p, R, v, a = hold(t, p_start, R_start) if motion is None else \
        motion.sample(t, p_start, R_start)
    nf = len(task.force_axes)
    f_d = np.zeros((len(t), task.m))
    if nf and force is not None:  # no force reference: zero on every force axis
        f_d[:, :nf] = force.sample(t, nf)
    # The whole reference path, not only its start, must be reachable.
    if motion is not None and getattr(motion, "check_reachable", True):
        check_path_reachable(robot, task, p, R, q0, key="task.motion", t=t)
    return SampledReference(t, p, R, v, a, f_d)


def _limits(case: Case, robot: RobotModel) -> JointLimits:
    sim = case.simulation
    lim = sim.limits
    try:
        if lim.torque is not None:
            lim = replace(lim, torque=per_axis(lim.torque, robot.n, "simulation.limits.torque"))
        return lim.joint_limits(robot, sim.torque_limit)
    except ParameterError as exc:
        raise ConfigError(f"simulation.limits.{exc.key}", exc.message) from None


def build_case(case: Case) -> BuiltCase:
    """Build a checked :class:`BuiltCase` from a case (the one builder; the case is its only input).

    The arm is :func:`load_robot` of ``case.robot``; the wall, the plant, the
    sensors and the estimator are built by the factories their sections'
    registry entries name (:mod:`hybrid_impedance.registry`).

    Raises:
        ConfigError, URDFError, TaskError: with the offending key or name.
    """
    robot = load_robot(case.robot)
    n, sim = robot.n, case.simulation
    fr = case.robot.friction
    friction = Friction(per_axis(fr.viscous, n, "robot.friction.viscous"),
                        per_axis(fr.coulomb, n, "robot.friction.coulomb"),
                        float(fr.smoothing_velocity))
    estimate = _estimate(case, robot)
    wall = _environment(case)
    task = _task_space(case, wall, n)
    tk = case.task
    gains = ImpedanceGains.critically_damped(tk.Md, tk.Kd) if tk.Bd == "critical" \
        else ImpedanceGains(np.asarray(tk.Md, float), np.asarray(tk.Bd, float),
                            np.asarray(tk.Kd, float))
    q0, p_start, R_start = _start(case, robot, task, wall)
    # the step of our own integrator (docs/engines.md)
    if getattr(case.plant, "engine", None) == "pinocchio":
        try:
            check_integration_step(robot, friction, q0, sim.control_period / sim.substeps,
                                   sim.integrator, wall)
        except ParameterError as exc:  # the message names the joint, the term and the fix
            raise ConfigError("simulation.integration_step", exc.message) from None
    reference = _reference(case, robot, task, q0, p_start, R_start)
    nullspace = None
    if tk.nullspace is not None:
        ns = tk.nullspace
        # a configuration (nq,): the controller takes pin.difference to it
        posture = q0 if ns.posture is None else \
            robot.configuration(per_axis(ns.posture, n, "task.nullspace.posture"))
        nullspace = NullspaceGains(posture, per_axis(ns.stiffness, n, "task.nullspace.stiffness"),
                                   per_axis(ns.damping, n, "task.nullspace.damping"))
    plant = _plant(case, robot, friction, wall)
    return BuiltCase(robot, estimate, plant, wall, task, gains, reference,
                    q0, float(sim.control_period), nullspace, tk.singularity, sim.substeps,
                    sim.integrator, _limits(case, robot), float(sim.eps_tolerance),
                    _sensors(case, n), _payload(case, plant),
                    _layers(case, task, gains, reference))


def _layers(case: Case, task: TaskSpace, gains: ImpedanceGains,
            reference: SampledReference) -> ControllerSpec:
    """The ``controller`` section, checked and resolved for this task.

    The guard's band is checked against the control period (and, when not given,
    set to [40 Hz, its Nyquist rate]), its threshold, when not given, is a tenth of
    the largest target force; the tank's bound,
    when not given, is the task's energy (:func:`~hybrid_impedance.control.
    passivity.task_energy` of the reference in task coordinates and K_d).
    """
    ly = case.controller
    guard, tank = ly.guard, ly.passivity
    if guard is not None:
        dt = float(case.simulation.control_period)
        try:
            guard.bins(dt)
        except ParameterError as exc:
            raise ConfigError(f"controller.guard.{exc.key}", exc.message) from None
        f_max = float(np.max(np.abs(reference.f_d[:, task.force_mask]), initial=0.0))
        try:
            ly = ly.model_copy(update={"guard": guard.resolved(dt, f_max)})
        except ParameterError as exc:
            raise ConfigError(f"controller.guard.{exc.key}", exc.message) from None
    if tank is None:
        return ly
    try:
        energy = 0.0 if tank.bound is not None else task_energy(
            task.force_mask, gains.Kd, task.coordinates_batch(reference.p, reference.R),
            reference.f_d)
        return ly.model_copy(update={"passivity": tank.resolved(energy)})
    except ParameterError as exc:
        raise ConfigError(f"controller.passivity.{exc.key}", exc.message) from None


def _payload(case: Case, plant: Plant) -> ScheduledPayload | None:
    """The case's payload for the loop, refused here when the plant cannot take one."""
    p = case.payload
    if p is None:
        return None
    payload = ScheduledPayload(float(p.at), float(p.mass), np.asarray(p.com, float),
                               np.diag(np.asarray(p.inertia, float)))
    try:
        check_plant_takes(plant, payload)
    except ParameterError:
        engine = getattr(case.plant, "engine", type(case.plant).__name__)
        raise ConfigError("payload", f"plant.engine '{engine}' ({type(plant).__name__}) "
                          "cannot take a payload; the simulated plants (pinocchio, mujoco) "
                          "can") from None
    return payload


def _environment(case: Case) -> Environment:
    """The case's environment: an object as it is, a section by its registered factory."""
    if isinstance(case.wall, Environment):
        return case.wall
    try:
        wall = ENVIRONMENTS.build(case.wall, EnvironmentContext())
    except ParameterError as exc:
        raise ConfigError(f"wall.{exc.key}" if exc.key else "wall", exc.message) from None
    if not isinstance(wall, Environment):
        raise ConfigError("wall.model", f"the factory of '{ENVIRONMENTS.entry_of(case.wall).name}'"
                          " returned a "
                          f"{type(wall).__name__}, not an Environment")
    return wall


def _sensors(case: Case, n: int) -> Any:
    """The case's sensors, checked against its control period, seeded by it unless they name one.

    A section's ``check(dt)`` runs here if it has one; a plug-in's is built
    once (and its estimator), so that its factory's errors come before the
    first run. A section with ``seed: None`` takes the case's seed.
    """
    sp, dt = case.sensors, float(case.simulation.control_period)
    acceleration = getattr(sp, "acceleration", None)
    try:
        if hasattr(sp, "check"):
            sp.check(dt)
        else:
            SENSORS.build(sp, SensorContext(n, dt))
            if acceleration is not None:  # a plug-in's section with the estimator's choice
                try:
                    ESTIMATORS.build(acceleration, EstimatorContext(dt))
                except ParameterError as exc:
                    raise ParameterError(f"acceleration.{exc.key}", exc.message) from None
    except ParameterError as exc:
        raise ConfigError(f"sensors.{exc.key}", exc.message) from None
    if getattr(sp, "seed", 0) is not None:
        return sp
    return sp.model_copy(update={"seed": case.seed}) if hasattr(sp, "model_copy") \
        else replace(sp, seed=case.seed)


#: Where a plant's parameter comes from in a case (anything else: ``plant.<key>``).
_PLANT_KEYS = {"engine": "plant.engine", "integrator": "simulation.integrator",
               "substeps": "simulation.integration_step", "friction": "wall.friction",
               "timestep": "plant.mujoco.timestep", "environment": "wall.model",
               "robot": "plant.engine", "urdf": "robot.urdf",
               "locked_joints": "robot.locked_joints", "law": "wall.law"}


def _plant(case: Case, robot: RobotModel, friction: Friction, wall: Environment) -> Plant:
    sim = case.simulation
    ctx = PlantContext(robot, friction, wall, float(sim.control_period), sim.substeps,
                       sim.integrator)
    section = case.plant
    act = getattr(section, "actuation", None)
    if isinstance(act, ActuationSpec) and act.seed is None and not act.ideal:
        # the actuators' noise: its own stream of the case's seed (as the sensors')
        section = section.model_copy(update={"actuation": replace(act, seed=case.seed)})
    try:
        plant = PLANTS.build(section, ctx)
    except ParameterError as exc:
        raise ConfigError(_PLANT_KEYS.get(exc.key, f"plant.{exc.key}"), exc.message) from None
    if not isinstance(plant, Plant):
        raise ConfigError("plant.engine", f"the factory of '{PLANTS.entry_of(case.plant).name}' "
                          "returned a "
                          f"{type(plant).__name__}, not a hybrid_impedance.plants.Plant")
    return plant
