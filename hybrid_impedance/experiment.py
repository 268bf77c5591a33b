"""From a validated config to objects, and running an experiment's cases.

This is the glue between the config layer and the library: it turns a
:class:`~hybrid_impedance.config.CaseConfig` into a model, a wall, a task, a
controller and references, then runs the simulation loop.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from .compensators import Compensator, NetworkWeights, NeuralCompensator, NoCompensator
from .config import CaseConfig, ExperimentConfig
from .controller import (
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
    SingularityDamping,
)
from .environment import MillsLockhorstWall
from .errors import ConfigError, HybridImpedanceError, SimulationFault, TaskError
from .ik import check_path_reachable, solve_ik
from .limits import JointLimits
from .metrics import compute_metrics
from .model import Friction, RobotModel, load_urdf
from .simulation import Event, Plant, SimulationResult, simulate
from .task import SampledReference, TaskSpace, frame_from_normal, pose_trajectory, ramp


@dataclass
class Scenario:
    """Everything one closed-loop run needs, built and checked."""

    robot: RobotModel
    estimate: RobotModel
    plant: Plant
    wall: MillsLockhorstWall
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

    def controller(self, compensator: Compensator) -> HybridImpedanceController:
        return HybridImpedanceController(self.estimate, self.task, self.gains, compensator,
                                         self.dt, nullspace=self.nullspace, damping=self.damping)

    def run(self, compensator: Compensator) -> SimulationResult:
        return simulate(self.plant, self.controller(compensator), self.reference, self.q0,
                        substeps=self.substeps, integrator=self.integrator,
                        limits=self.limits)


def _vec(v, n: int, key: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.size != n:
        raise ConfigError(key, f"needs 1 or {n} values, got {a.size}")
    return a


def _rotation(rpy) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*rpy)


def build_scenario(cfg: CaseConfig, robot: RobotModel | None = None) -> Scenario:
    """Build a checked :class:`Scenario` from a case config.

    Raises:
        ConfigError, URDFError, TaskError: with the offending key or name.
    """
    rc = cfg.robot
    if robot is None:
        robot = load_urdf(rc.urdf, rc.tool_frame, package_dirs=rc.package_dirs,
                          locked_joints=rc.locked_joints, q_lock=rc.q_lock)
    n = robot.n
    friction = Friction(_vec(rc.friction.viscous, n, "robot.friction.viscous"),
                        _vec(rc.friction.coulomb, n, "robot.friction.coulomb"),
                        rc.friction.smoothing_velocity)
    ec = cfg.estimate
    try:
        estimate = robot.perturbed(_vec(ec.mass_scale, n, "estimate.mass_scale"),
                                   _vec(ec.com_scale, n, "estimate.com_scale"),
                                   _vec(ec.inertia_scale, n, "estimate.inertia_scale"))
    except ValueError as exc:
        raise ConfigError("estimate", str(exc)) from None
    wc = cfg.wall
    wall = MillsLockhorstWall(np.array(wc.point), np.array(wc.normal), wc.Ke1, wc.Ke2, wc.Be)
    tc = cfg.task
    task = TaskSpace(frame_from_normal(wc.normal, wc.tangent), wall.point,
                     tuple(tc.force_axes), tuple(tc.impedance_axes))
    if task.m > n:
        raise ConfigError("task", f"{task.m} task axes {list(task.axes)} but the arm "
                          f"'{robot.model.name}' has only {n} joints")
    Bd = 2.0 * np.sqrt(np.array(tc.Md) * np.array(tc.Kd)) if tc.Bd == "critical" else tc.Bd
    gains = ImpedanceGains(np.array(tc.Md), np.array(Bd, float), np.array(tc.Kd))

    seed = np.asarray(tc.seed_posture, dtype=float)
    if seed.shape != (n,):
        raise ConfigError("task.seed_posture", f"needs {n} joint values, got {seed.size}")
    R_seed = robot.tool_pose(seed).rotation
    # The tool starts `standoff` in front of the wall point task.start.position.
    standoff = tc.start.standoff
    p_start = np.array(tc.start.position) + standoff * wall.normal
    R_start = R_seed if tc.start.rpy is None else _rotation(tc.start.rpy)
    q0 = solve_ik(robot, task, p_start, R_start, seed, what="the start pose (task.start)")
    T0 = robot.tool_pose(q0)
    R_start = T0.rotation if tc.start.rpy is None else R_start
    depth = wall.penetration(T0.translation)
    if abs(depth + standoff) > 1e-6:
        where = f"{abs(depth) * 1e3:.3f} mm {'behind' if depth > 0 else 'in front of'} the wall"
        if standoff:
            raise TaskError(f"task.start: the tool starts {where}, not {standoff * 1e3:.3f} mm "
                            "in front of it (task.start.standoff); task.start.position must "
                            "lie on the wall surface")
        raise TaskError(f"task.start: the tool starts {where}; task.start.position must lie on "
                        "the wall surface (task.start.standoff starts it off the wall)")

    sc = cfg.simulation
    dt = sc.control_period
    t = np.arange(sc.n_samples) * dt
    mc = tc.motion
    R_end = R_start if mc.end.rpy is None else _rotation(mc.end.rpy)
    p, R, v, a = pose_trajectory(t, p_start, np.array(mc.end.position), R_start, R_end,
                                 mc.duration, mc.profile, mc.start_time)
    fc = tc.force
    nf = len(task.force_axes)
    f_d = np.zeros((len(t), task.m))
    if nf:
        f_d[:, :nf] = ramp(t, _vec(fc.start, nf, "task.force.start"),
                           _vec(fc.end, nf, "task.force.end"), fc.duration, fc.profile,
                           fc.start_time)
    reference = SampledReference(t, p, R, v, a, f_d)
    # The whole reference path, not only its start, must be reachable.
    check_path_reachable(robot, task, p, R, q0, key="task.motion", t=t)

    nullspace = None
    if tc.nullspace is not None:
        ns = tc.nullspace
        posture = q0 if ns.posture is None else _vec(ns.posture, n, "task.nullspace.posture")
        nullspace = NullspaceGains(posture, _vec(ns.stiffness, n, "task.nullspace.stiffness"),
                                   _vec(ns.damping, n, "task.nullspace.damping"))
    damping = SingularityDamping(tc.singularity.sigma_threshold, tc.singularity.max_damping)
    plant = Plant(robot, friction, wall)
    lc = sc.limits
    limits = JointLimits.from_robot(
        robot, torque_mode=sc.torque_limit,
        torque=None if lc.torque is None else _vec(lc.torque, n, "simulation.limits.torque"),
        velocity_factor=lc.velocity_factor, position_margin=lc.position_margin,
        torque_divergence_factor=lc.torque_divergence_factor)
    return Scenario(robot, estimate, plant, wall, task, gains, reference, q0, dt, nullspace,
                    damping, sc.substeps, sc.integrator, limits)


def network_inputs(x_t: np.ndarray) -> np.ndarray:
    """(N, 3m) inputs [x_t(t), x_t(t−1), x_t(t−2)] from a logged (N, m) x_t, held at the start."""
    prev1 = np.vstack([x_t[:1], x_t[:-1]])
    prev2 = np.vstack([x_t[:1], prev1[:-1]])
    return np.hstack([x_t, prev1, prev2])


@dataclass
class CaseRun:
    """One case's outcome: logs, metrics and, for the network, its weights."""

    name: str
    config: CaseConfig
    scenario: Scenario
    result: SimulationResult
    metrics: dict
    weights_initial: NetworkWeights | None = None
    weights_final: NetworkWeights | None = None
    training_losses: list[float] = field(default_factory=list)
    seed: int = 0


def case_seed(cfg: CaseConfig) -> int:
    """The seed of a case's random numbers: ``compensator.init.seed``, else ``seed``."""
    s = cfg.compensator.init.seed
    return cfg.seed if s is None else s


def _uncompensated_key(cfg: CaseConfig) -> str:
    d = cfg.model_dump(mode="json")
    d.pop("name")
    d["compensator"] = {"type": "none"}
    return json.dumps(d, sort_keys=True)


def _load_weights(cfg: CaseConfig, m: int) -> NetworkWeights:
    cc = cfg.compensator
    try:
        return NetworkWeights.load(cc.init.file, m=m, hidden=cc.hidden)
    except ConfigError as exc:
        raise ConfigError("compensator.init.file", str(exc).removeprefix("weights: ")) from None


def make_compensator(cfg: CaseConfig, scenario: Scenario,
                     training_run: Callable[[], SimulationResult]):
    """The compensator of a case, its initial weights and off-line training losses."""
    cc, m = cfg.compensator, scenario.task.m
    if cc.type == "none":
        return NoCompensator(m), None, []
    rng = np.random.default_rng(case_seed(cfg))
    if cc.init.method == "file":
        weights = _load_weights(cfg, m)
        return NeuralCompensator(weights, cc.eta, cc.alpha), weights, []
    nn = NeuralCompensator(NetworkWeights.random(m, cc.hidden, rng, cc.init.scale),
                           cc.eta, cc.alpha)
    losses: list[float] = []
    if cc.init.method == "offline":
        # Pattern learning on a run without compensation: there Φ = 0, so ε = Ψ.
        base = training_run()
        ok = np.all(np.isfinite(base.eps), axis=1) & np.all(np.isfinite(base.x_t), axis=1)
        if ok.any():  # a training run stopped by a fault at its start leaves nothing to fit
            losses = nn.fit(network_inputs(base.x_t)[ok], base.eps[ok], cc.init.epochs,
                            rng).tolist()
    return nn, nn.initial_weights.copy(), losses


def _finite_weights(comp: Compensator) -> bool:
    if not isinstance(comp, NeuralCompensator):
        return True
    w = comp.initial_weights
    return all(np.all(np.isfinite(a)) for a in (w.W1, w.B1, w.W2, w.B2))


def run_case(cfg: CaseConfig, *, cache: dict | None = None,
             robot: RobotModel | None = None) -> CaseRun:
    """Build and run one case. ``cache`` shares uncompensated runs between cases
    (the without-NN case doubles as the with-NN case's off-line training data)."""
    cache = {} if cache is None else cache
    scenario = build_scenario(cfg, robot)

    def training_run() -> SimulationResult:
        key = _uncompensated_key(cfg)
        if key not in cache:
            cache[key] = scenario.run(NoCompensator(scenario.task.m))
        return cache[key]

    comp, w0, losses = make_compensator(cfg, scenario, training_run)
    if cfg.compensator.type == "none":
        result = training_run()
    elif not _finite_weights(comp):
        # The off-line stage diverged: a fault of this case, with no samples.
        fault = SimulationFault(
            "training_diverged", 0.0, "the network's off-line training diverged (loss "
            f"{losses[0]:.4g} in the first epoch, {losses[-1]:.4g} in the last); lower "
            "compensator.eta or compensator.init.scale", {"losses": losses})
        result = replace(training_run().truncated(0), completed=False, fault=fault,
                         events=[Event(0.0, fault.kind, fault.values)])
    else:
        result = scenario.run(comp)
    metrics = compute_metrics(result, cfg.simulation.eps_tolerance)
    w1 = comp.w.copy() if isinstance(comp, NeuralCompensator) else None
    return CaseRun(cfg.name, cfg, scenario, result, metrics, w0, w1, losses, case_seed(cfg))


def _case_names(cfg: ExperimentConfig, cases: list[str] | None) -> list[str]:
    names = list(cfg.cases) if cases is None else cases
    for c in names:
        if c not in cfg.cases:
            raise ConfigError("cases", f"no case '{c}'; cases: {', '.join(cfg.cases)}")
    return names


def _robot(robots: dict, cfg: CaseConfig) -> RobotModel:
    rc = cfg.robot
    key = json.dumps(rc.model_dump(mode="json", exclude={"friction"}), sort_keys=True)
    if key not in robots:
        robots[key] = load_urdf(rc.urdf, rc.tool_frame, package_dirs=rc.package_dirs,
                                locked_joints=rc.locked_joints, q_lock=rc.q_lock)
    return robots[key]


def check_experiment(cfg: ExperimentConfig, cases: list[str] | None = None) -> None:
    """Build every named case's scenario without running it: all bad input
    (URDF, names, reachability, limits) is reported before the first case runs,
    not hours into a sweep.

    Raises:
        ConfigError, URDFError, TaskError: the first problem found.
    """
    robots: dict = {}
    for name in _case_names(cfg, cases):
        case = cfg.cases[name]
        try:
            scenario = build_scenario(case, _robot(robots, case))
            cc = case.compensator
            if cc.type == "nn" and cc.init.method == "file":
                _load_weights(case, scenario.task.m)
        except HybridImpedanceError as exc:
            # Say which case, unless the base config (shared by all) fails alike.
            if len(cfg.cases) > 1 and _error_of(cfg.base, robots) != str(exc):
                exc.args = (f"case {name}: {exc}",)
            raise


def _error_of(case: CaseConfig, robots: dict) -> str | None:
    try:
        build_scenario(case, _robot(robots, case))
    except HybridImpedanceError as exc:
        return str(exc)
    return None


def run_experiment(cfg: ExperimentConfig, cases: list[str] | None = None,
                   progress: Callable[[str], None] | None = None) -> dict[str, CaseRun]:
    """Run the named cases (default: all) of an experiment, in order."""
    names = _case_names(cfg, cases)
    cache: dict = {}
    robots: dict = {}
    out = {}
    for name in names:
        if progress:
            progress(name)
        out[name] = run_case(cfg.cases[name], cache=cache, robot=_robot(robots, cfg.cases[name]))
    return out
