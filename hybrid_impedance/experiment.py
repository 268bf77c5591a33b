"""One contact experiment: a :class:`~hybrid_impedance.spec.Case` built, run and saved.

``hic-run`` and the Python API meet here. A YAML case is already a
:class:`~hybrid_impedance.spec.Case`; :class:`ContactExperiment` (the API's
keyword form, with live objects: a loaded arm, an environment, references)
assembles one. :func:`build_scenario` is the one builder (IK for the start
pose, references on the control grid, controller pieces), and
:meth:`ExperimentRun.save` writes the run folder from the
:class:`~hybrid_impedance.spec.Experiment` it ran, dumped as YAML.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg

from .compensators import Compensator, NetworkWeights, NeuralCompensator, NoCompensator
from .controller import HybridImpedanceController, ImpedanceGains, NullspaceGains
from .environment import Environment
from .errors import ConfigError, HybridImpedanceError, ParameterError, SimulationFault, TaskError
from .ik import check_path_reachable, solve_ik
from .limits import JointLimits
from .metrics import compute_metrics, posture_metrics
from .model import Friction, RobotModel
from .simulation import Event, Plant, SimulationResult, simulate
from .spec import Case, Experiment, NeuralNetwork, NoCompensation, Perturbation, Wall, per_axis
from .task import SampledReference, TaskSpace, frame_from_normal

#: Largest h·λ on the negative real axis for which explicit RK4 / Euler are stable.
_STABILITY_LIMIT = {"rk4": 2.785, "euler": 2.0}

CompensatorChoice = NoCompensation | NeuralNetwork | Compensator


@dataclass
class Scenario:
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
    damping: object
    substeps: int
    integrator: str
    limits: JointLimits
    eps_tolerance: float = 0.1

    @property
    def wall(self) -> Environment:
        """Deprecated name of :attr:`environment` (removed in the next release)."""
        import warnings

        warnings.warn("Scenario.wall is deprecated; use Scenario.environment",
                      DeprecationWarning, stacklevel=2)
        return self.environment

    def controller(self, compensator: Compensator) -> HybridImpedanceController:
        """The hybrid impedance controller of this scenario with Φ = ``compensator``."""
        return HybridImpedanceController(self.estimate, self.task, self.gains, compensator,
                                         self.dt, nullspace=self.nullspace, damping=self.damping)

    def run(self, compensator: Compensator) -> SimulationResult:
        """Simulate the closed loop with ``compensator``."""
        return simulate(self.plant, self.controller(compensator), self.reference, self.q0,
                        substeps=self.substeps, integrator=self.integrator,
                        limits=self.limits)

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
        config: the case, when it has a YAML form.
        seed: the seed of the case's random numbers (None when none were drawn).
    """

    name: str
    scenario: Scenario
    result: SimulationResult
    metrics: dict
    weights_initial: NetworkWeights | None = None
    weights_final: NetworkWeights | None = None
    training_losses: list[float] = field(default_factory=list)
    config: Case | None = None
    seed: int | None = None


@dataclass
class ExperimentRun:
    """The cases of one experiment, run: what ``hic-run`` prints and writes.

    Attributes:
        name: experiment (run-folder) name.
        cases: case name → :class:`CaseRun`.
        spec: the experiment that ran, when it has a YAML form.
        compare: reference numbers per case, printed beside the results.
    """

    name: str
    cases: dict[str, CaseRun]
    spec: Experiment | None = None
    compare: dict = field(default_factory=dict)

    @property
    def config(self) -> dict | None:
        """The resolved config mapping (``config.resolved.yaml``), or None."""
        return None if self.spec is None else self.spec.raw

    @property
    def metrics(self) -> dict[str, dict]:
        """Case name → metrics."""
        return {name: r.metrics for name, r in self.cases.items()}

    def table(self) -> str:
        """The SSE table ``hic-run`` prints."""
        from .io.run_folder import sse_table

        return sse_table(self.metrics, self.compare)

    def save(self, out: str | os.PathLike, *, figures: bool = True, force: bool = False,
             html: bool = False):
        """Write the run folder ``hic-run`` writes; returns its path.

        CSV logs, metrics.json, weights, events, figures and, when the
        experiment has a YAML form, ``config.resolved.yaml`` that ``hic-run``
        repeats exactly.
        """
        from .io.run_folder import write_run_folder

        return write_run_folder(out, self.cases, name=self.name, spec=self.spec,
                                compare=self.compare, figures=figures, force=force, html=html)


# --------------------------------------------------------------------------- the robot cache

_ROBOTS: dict = {}


def load_robot(robot) -> RobotModel:
    """The arm a :class:`~hybrid_impedance.spec.Robot` section names, loaded once per
    process (keyed by the section without its friction, and the URDF's mtime)."""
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


def _task_space(case: Case, wall: Environment, frame, tangent, n: int) -> TaskSpace:
    tk = case.task
    if frame is not None:
        R_wt, p_wt = (np.asarray(a, dtype=float) for a in frame)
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


def _start(case: Case, robot: RobotModel, task: TaskSpace, wall: Environment,
           start_on_wall: bool):
    """(q0, p_start, R_start): the start posture solved by IK, the start pose."""
    st = case.task.start
    seed = np.asarray(case.task.seed_posture, dtype=float)
    if seed.shape != (robot.n,):
        raise ConfigError("task.seed_posture", f"needs {robot.n} joint values, got {seed.size}")
    R_start = st.R(robot.tool_pose(seed).rotation)
    p_start = np.asarray(st.position, dtype=float)
    standoff = float(st.standoff)
    if standoff:
        if not hasattr(wall, "normal"):
            raise ConfigError("task.start.standoff", f"{type(wall).__name__} has no normal "
                              "to stand off along")
        # The tool starts `standoff` in front of the wall point task.start.position.
        p_start = p_start + standoff * np.asarray(wall.normal, dtype=float)
    q0 = solve_ik(robot, task, p_start, R_start, seed)
    T0 = robot.tool_pose(q0)
    if not st.oriented:
        R_start = T0.rotation
    if start_on_wall and hasattr(wall, "penetration"):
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
    return q0, p_start, R_start


def _reference(case: Case, robot, task, q0, p_start, R_start) -> SampledReference:
    sim = case.simulation
    t = np.arange(sim.n_samples) * sim.control_period
    p, R, v, a = case.task.motion.sample(t, p_start, R_start)
    nf = len(task.force_axes)
    f_d = np.zeros((len(t), task.m))
    if nf:
        f_d[:, :nf] = case.task.force.sample(t, nf)
    # The whole reference path, not only its start, must be reachable.
    if getattr(case.task.motion, "check_reachable", True):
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


def build_scenario(case: Case, robot: RobotModel | None = None, *,
                   environment: Environment | None = None, frame=None, tangent=None,
                   start_on_wall: bool = True) -> Scenario:
    """Build a checked :class:`Scenario` from a case (the one builder).

    Args:
        case: the validated experiment.
        robot: the arm, when loaded (default: :func:`load_robot` of ``case.robot``).
        environment: the environment object (default: built from ``case.wall``).
        frame: (R_world_task, p_world_task), for environments that are not a plane.
        tangent: world direction of the task x axis (default: ``case.wall.tangent``).
        start_on_wall: require the start pose on the surface (within 1 µm).

    Raises:
        ConfigError, URDFError, TaskError: with the offending key or name.
    """
    robot = load_robot(case.robot) if robot is None else robot
    n, sim = robot.n, case.simulation
    fr = case.robot.friction
    friction = Friction(per_axis(fr.viscous, n, "robot.friction.viscous"),
                        per_axis(fr.coulomb, n, "robot.friction.coulomb"),
                        float(fr.smoothing_velocity))
    estimate = _estimate(case, robot)
    wall = environment if environment is not None else (
        case.wall.build() if isinstance(case.wall, Wall) else case.wall)
    if tangent is None and isinstance(case.wall, Wall):
        tangent = case.wall.tangent
    task = _task_space(case, wall, frame, tangent, n)
    tk = case.task
    gains = ImpedanceGains.critically_damped(tk.Md, tk.Kd) if tk.Bd == "critical" \
        else ImpedanceGains(np.asarray(tk.Md, float), np.asarray(tk.Bd, float),
                            np.asarray(tk.Kd, float))
    q0, p_start, R_start = _start(case, robot, task, wall, start_on_wall)
    check_integration_step(robot, friction, q0, sim.control_period / sim.substeps,
                           sim.integrator)
    reference = _reference(case, robot, task, q0, p_start, R_start)
    nullspace = None
    if tk.nullspace is not None:
        ns = tk.nullspace
        posture = q0 if ns.posture is None else per_axis(ns.posture, n, "task.nullspace.posture")
        nullspace = NullspaceGains(posture, per_axis(ns.stiffness, n, "task.nullspace.stiffness"),
                                   per_axis(ns.damping, n, "task.nullspace.damping"))
    return Scenario(robot, estimate, Plant(robot, friction, wall), wall, task, gains, reference,
                    q0, float(sim.control_period), nullspace, tk.singularity, sim.substeps,
                    sim.integrator, _limits(case, robot), float(sim.eps_tolerance))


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


# --------------------------------------------------------------------------- running


def load_weights(spec: NeuralNetwork, m: int) -> NetworkWeights:
    """The weights file of a network with ``init.method: file``, checked against m and hidden.

    Raises:
        ConfigError: on ``compensator.init.file``: missing, unreadable, wrong shapes.
    """
    try:
        return NetworkWeights.load(spec.init.file, m=m, hidden=spec.hidden)
    except ParameterError as exc:
        raise ConfigError("compensator.init.file", exc.message) from None


def make_compensator(spec: CompensatorChoice, m: int, baseline: Callable[[], SimulationResult],
                     seed: int = 0):
    """(compensator, initial weights, off-line losses) for a choice and task dimension m.

    The paper's network has 3m inputs and m outputs. ``offline`` pattern
    learning runs on the uncompensated run (there Φ = 0, so ε = Ψ).
    ``seed`` is the case's, used when the network names none.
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
    rng = np.random.default_rng(spec.seed_in(seed))
    if spec.init.method == "file":
        weights = load_weights(spec, m)
        return NeuralCompensator(weights, spec.eta, spec.alpha), weights, []
    nn = NeuralCompensator(NetworkWeights.random(m, spec.hidden, rng, spec.init.scale),
                           spec.eta, spec.alpha)
    losses: list[float] = []
    if spec.init.method == "offline":
        base = baseline()
        ok = np.all(np.isfinite(base.eps), axis=1) & np.all(np.isfinite(base.x_t), axis=1)
        if ok.any():  # a baseline stopped by a fault at its start leaves nothing to fit
            losses = nn.fit(NeuralCompensator.delay_line(base.x_t)[ok], base.eps[ok],
                            spec.init.epochs, rng).tolist()
    return nn, nn.initial_weights.copy(), losses


def _diverged(baseline: SimulationResult, losses: list[float]) -> SimulationResult:
    """The off-line stage diverged: a fault of this case, with no samples."""
    first = f"{losses[0]:.4g}" if losses else "?"
    fault = SimulationFault(
        "training_diverged", 0.0, f"the network's off-line training diverged (loss "
        f"{first} in the first epoch, {losses[-1] if losses else '?'} in the last); "
        "lower compensator.eta or compensator.init.scale", {"losses": losses})
    return replace(baseline.truncated(0), completed=False, fault=fault,
                   events=[Event(0.0, fault.kind, fault.values)])


def run_scenario(sc: Scenario, spec: CompensatorChoice, name: str,
                 baseline: Callable[[], SimulationResult], seed: int = 0) -> CaseRun:
    """Run one case of a built scenario; ``baseline`` returns its uncompensated run."""
    comp, w0, losses = make_compensator(spec, sc.task.m, baseline, seed)
    if isinstance(spec, NoCompensation):
        result = baseline()
    elif w0 is not None and not all(np.all(np.isfinite(a)) for a in (w0.W1, w0.B1, w0.W2,
                                                                       w0.B2)):
        result = _diverged(baseline(), losses)
    else:
        result = sc.run(comp)
    w1 = comp.w.copy() if isinstance(comp, NeuralCompensator) else None
    drawn = isinstance(spec, NeuralNetwork) and spec.init.method != "file"
    return CaseRun(name, sc, result, sc.metrics(result), w0, w1, losses,
                   seed=spec.seed_in(seed) if drawn else None)


def run_case(case: Case, *, cache: dict | None = None, robot: RobotModel | None = None,
             scenario: Scenario | None = None) -> CaseRun:
    """Build (unless given) and run one case.

    ``cache`` shares uncompensated runs between cases (the without-NN case
    doubles as the with-NN case's off-line training data).
    """
    cache = {} if cache is None else cache
    sc = build_scenario(case, robot) if scenario is None else scenario
    key = case.uncompensated_key()

    def baseline() -> SimulationResult:
        if key not in cache:
            cache[key] = sc.run(NoCompensator(sc.task.m))
        return cache[key]

    run = run_scenario(sc, case.compensator, case.name, baseline, case.seed)
    run.config = case
    return run


def _case_names(cfg: Experiment, cases: list[str] | None) -> list[str]:
    names = list(cfg.cases) if cases is None else cases
    for c in names:
        if c not in cfg.cases:
            raise ConfigError("cases", f"no case '{c}'; cases: {', '.join(cfg.cases)}")
    return names


def _prepare(case: Case) -> Scenario:
    scenario = build_scenario(case)
    if isinstance(case.compensator, NeuralNetwork) and case.compensator.init.method == "file":
        load_weights(case.compensator, scenario.task.m)
    return scenario


def prepare_experiment(cfg: Experiment, cases: list[str] | None = None) -> dict[str, Scenario]:
    """Build every named case's scenario (once) without running it.

    All bad input (URDF, names, reachability, limits, weights files) is
    reported before the first case runs, not hours into a sweep.

    Raises:
        ConfigError, URDFError, TaskError: the first problem found; prefixed
            with ``case <name>:`` when only that case (not the base) has it.
    """
    out = {}
    for name in _case_names(cfg, cases):
        try:
            out[name] = _prepare(cfg.cases[name])
        except HybridImpedanceError as exc:
            if len(cfg.cases) > 1 and _error_of(cfg.base) != str(exc):
                exc.args = (f"case {name}: {exc}",)  # the message stays one line
            raise
    return out


def _error_of(case: Case) -> str | None:
    try:
        _prepare(case)
    except HybridImpedanceError as exc:
        return str(exc)
    return None


def run_experiment(cfg: Experiment, cases: list[str] | None = None,
                   progress: Callable[[str], None] | None = None,
                   scenarios: dict[str, Scenario] | None = None) -> dict[str, CaseRun]:
    """Run the named cases (default: all) of an experiment, in order.

    ``scenarios`` are those :func:`prepare_experiment` built (built here otherwise).
    """
    names = _case_names(cfg, cases)
    scenarios = prepare_experiment(cfg, names) if scenarios is None else scenarios
    cache: dict = {}
    out = {}
    for name in names:
        if progress:
            progress(name)
        out[name] = run_case(cfg.cases[name], cache=cache, scenario=scenarios[name])
    return out


__all__ = ["CaseRun", "ExperimentRun", "Perturbation", "Scenario",
           "build_scenario", "check_integration_step", "load_robot", "make_compensator",
           "prepare_experiment", "run_case", "run_experiment", "run_scenario"]
