"""The simulation loop: plant + environment integrated together, controller sampled.

The plant is the true model with joint friction; the controller sees only its
estimate and the measured wrench. Torque is held between control samples
(zero-order hold) while the plant and the environment's internal state are
integrated by fixed-step fourth-order Runge–Kutta (or explicit Euler).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .controller import HybridImpedanceController
from .environment import _NO_FORCE, Environment
from .errors import SimulationFault, TaskError
from .estimators import TaskSample
from .limits import JointLimits
from .model import Friction, RobotModel
from .sensors import Sensors, SensorSpec
from .task import SampledReference

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class Event:
    """Something that happened during a run.

    Attributes:
        t: time, s.
        kind: ``contact_lost``, ``contact_made``, ``singularity_damping_on``,
            ``singularity_damping_off``, ``torque_saturated`` (a saturation
            episode starts), ``torque_saturation_ended``, or a fault kind
            (``non_finite``, ``position_limit``, ``velocity_limit``,
            ``torque_limit``, ``torque_divergence``, ``numerical_failure``).
        values: context (numbers, names).
    """

    t: float
    kind: str
    values: dict = field(default_factory=dict)


@dataclass
class SimulationResult:
    """Logs of one run, one row per control sample (N rows, time t_k = k dt).

    Per-sample arrays hold the state at t_k and what the controller did with
    it; ``eps`` on row k is ε of the interval [t_k, t_k+1]. Task-space arrays
    are (N, m) in task-vector order, joint arrays (N, n). ``tau`` is the
    torque applied, ``tau_cmd`` the controller's command (they differ where a
    torque limit saturated it).

    State, task and force arrays (``q``, ``x``, ``e``, ``f_e``, ...) are the
    TRUE signals. With non-ideal sensors, ``q_meas``, ``dq_meas`` (N, n) and
    ``x_meas``, ``dx_meas``, ``f_e_meas`` (N, m) are what the controller was
    given (None with ideal sensors, where they equal the true ones).
    """

    axes: tuple[str, ...]
    force_mask: np.ndarray
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    tau_friction: np.ndarray
    tau_contact: np.ndarray
    p_world: np.ndarray
    p_ref: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    dx: np.ndarray
    dx_ref: np.ndarray
    e: np.ndarray
    de: np.ndarray
    xdd_t: np.ndarray
    phi: np.ndarray
    eps: np.ndarray
    x_t: np.ndarray
    f_e: np.ndarray
    f_d: np.ndarray
    f_contact: np.ndarray
    penetration: np.ndarray
    env_state: np.ndarray
    sigma_min: np.ndarray
    damping: np.ndarray
    events: list[Event]
    completed: bool = True
    fault: SimulationFault | None = None
    tau_cmd: np.ndarray | None = None
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None
    x_meas: np.ndarray | None = None
    dx_meas: np.ndarray | None = None
    f_e_meas: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    def truncated(self, k: int) -> SimulationResult:
        """The first k rows (after a fault)."""
        out = {}
        for name, val in vars(self).items():
            out[name] = val[:k] if isinstance(val, np.ndarray) and name != "force_mask" else val
        return SimulationResult(**out)


class Plant:
    """The true arm with joint friction, in contact with an environment.

    Computes the right-hand side of eq 1: M q̈ = τ − C q̇ − g − d(q̇) + J_linᵀ F,
    where F is the force of the environment on the tool (= −f_e).
    """

    def __init__(self, robot: RobotModel, friction: Friction, environment: Environment):
        self.robot = robot
        self.friction = friction
        self.environment = environment
        self.n = robot.n

    def contact(self, q, dq, s):
        """(F_world (3,), ṡ, J_lin (3, n)): the environment's force on the tool at a state.

        F is the environment's ``_NO_FORCE`` when nothing touches the tool.
        """
        model, data, fid = self.robot.model, self.robot.data, self.robot.tool_id
        Jl = pin.computeFrameJacobian(model, data, q, fid, _LWA)[:3]  # also places the frame
        env = self.environment
        F, ds = env.force_and_rate(data.oMf[fid].translation,
                                   Jl @ dq if env.uses_velocity else None, s)
        return F, ds, Jl

    def accel(self, q, dq, tau, F, Jl):
        """q̈ (n,) and d(q̇) (n,) under torque tau and contact force F (eq 1)."""
        d = self.friction.torque(dq)
        tau_net = tau - d
        if F is not _NO_FORCE:
            tau_net += Jl.T @ F
        return pin.aba(self.robot.model, self.robot.data, q, dq, tau_net), d

    def derivative(self, y: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ẏ for the stacked state y = [q; q̇; s] (2n + n_s,) under torque tau:
        :meth:`contact` then :meth:`accel`, the integrator's right-hand side."""
        n = self.n
        q, dq, s = y[:n], y[n:2 * n], y[2 * n:]
        F, ds, Jl = self.contact(q, dq, s)
        out = np.empty_like(y)
        out[:n] = dq
        out[n:2 * n] = self.accel(q, dq, tau, F, Jl)[0]
        out[2 * n:] = ds
        return out


def _rk4(plant: Plant, y, tau, h, k1=None):
    f = plant.derivative
    k1 = f(y, tau) if k1 is None else k1
    k2 = f(y + (0.5 * h) * k1, tau)
    k3 = f(y + (0.5 * h) * k2, tau)
    k4 = f(y + h * k3, tau)
    return y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def _euler(plant: Plant, y, tau, h, k1=None):
    return y + h * (plant.derivative(y, tau) if k1 is None else k1)


INTEGRATORS = {"rk4": _rk4, "euler": _euler}


def integrate_stacked(plant: Plant, y: np.ndarray, tau: np.ndarray, dt: float,
                      substeps: int = 1, method: str = "rk4",
                      k1: np.ndarray | None = None) -> np.ndarray:
    """Advance the stacked state y = [q; q̇; s] over dt with tau held, in
    ``substeps`` fixed steps; k1 is ẏ at the start when already known."""
    step = INTEGRATORS[method]
    h = dt / substeps
    for _ in range(substeps):
        y = step(plant, y, tau, h, k1)
        k1 = None
    return y


def integrate(plant: Plant, q, dq, s, tau, dt: float, substeps: int = 1,
              method: str = "rk4", k1=None):
    """Advance (q, dq, s) over dt with tau held, in `substeps` fixed steps.

    k1: the derivative (q̈, ṡ) at the initial state, when already known.
    """
    n = plant.n
    y = np.concatenate([q, dq, s])
    if k1 is not None:
        k1 = np.concatenate([dq, k1[0], k1[1]])
    y = integrate_stacked(plant, y, tau, dt, substeps, method, k1)
    return y[:n], y[n:2 * n], y[2 * n:]


# Non-finite values are checked for explicitly, every cycle; numpy's overflow
# warnings would only add noise on stderr.
@np.errstate(all="ignore")
def simulate(plant: Plant, controller: HybridImpedanceController, reference: SampledReference,
             q0: np.ndarray, dq0: np.ndarray | None = None, *, substeps: int = 1,
             integrator: str = "rk4", torque_limit: np.ndarray | None = None,
             limits: JointLimits | None = None,
             sensors: Sensors | None = None) -> SimulationResult:
    """Run the closed loop over the reference's time grid.

    Args:
        plant: the true arm and its environment.
        controller: the controller (with its own model estimate).
        reference: references on the control grid; its spacing must equal
            the controller's dt.
        q0, dq0: initial joint state (dq0 defaults to zero).
        substeps: integration steps per control period.
        integrator: ``"rk4"`` or ``"euler"``.
        torque_limit: (n,) symmetric torque saturation, N·m (None: no limit);
            shorthand for ``limits=JointLimits.unbounded(n, tau_limit=...,
            torque_mode="saturate")``.
        limits: bounds checked every control cycle (default: only
            non-finite values are faults).
        sensors: what the controller is given of the sensed state and
            wrench (default: ideal sensors, the true values).

    Returns:
        The logs. When a state or torque crosses its bound, or a value is not
        finite, the run stops there: ``completed`` is False, ``fault`` says
        why (and is the last event); the rows before it are kept.
    """
    task, dt = controller.task, controller.dt
    est, env = controller.model, plant.environment
    n, m, N = plant.n, task.m, len(reference.t)
    q = np.array(q0, dtype=float)
    dq = np.zeros(n) if dq0 is None else np.array(dq0, dtype=float)
    s = env.initial_state()
    if limits is None:
        limits = JointLimits.unbounded(n, tuple(plant.robot.joint_names)
                                       if len(plant.robot.joint_names) == n else None,
                                       torque_limit, "none" if torque_limit is None
                                       else "saturate")

    # Per-sample records are kept as references in a list (cheaper than row
    # writes into preallocated arrays from Python) and stacked once at the end.
    rows: list[tuple] = []
    eps_rows: list[np.ndarray] = []
    penetration = getattr(env, "penetration", None)
    events: list[Event] = []
    fault = None
    in_contact = None
    damped = False
    saturated = 0  # samples in the current saturation episode
    w_e = np.zeros(6)

    # The reference's own task coordinates (x + e only on translational axes: the
    # rotational error is a log map, not a difference of coordinates).
    x_ref = np.array([task.coordinates(p, R) for p, R in zip(reference.p, reference.R)])
    controller.reset(est.state(q, dq))
    if sensors is None:
        sensors = Sensors(SensorSpec(), n, dt)
    sensors.reset()
    y = np.concatenate([q, dq, s])  # the integrator's stacked state
    q, dq, s = y[:n], y[n:2 * n], y[2 * n:]
    k = 0
    for k in range(N):
        t = reference.t[k]
        # Every cycle, like a real robot's controller: the measured state
        # within its bounds (and finite) before it is used ...
        fault = limits.check_state(t, q, dq, s)
        if fault is not None:
            events.append(Event(float(t), fault.kind, fault.values))
            break
        # The wrist sensor: the environment's force on the tool at this instant.
        F, ds, Jl = plant.contact(q, dq, s)
        w_e[:3] = -F  # f_e: force of the end-effector on the environment
        # What the controller is given (the very arrays with ideal sensors).
        meas = sensors.measure(k, q, dq, w_e)
        state = est.state(meas.q, meas.dq)
        truth = None if sensors.ideal else _true_task(plant.robot, task, q, dq, w_e,
                                                      reference, k)
        try:
            out = controller.step(state, reference.p[k], reference.R[k], reference.v[k],
                                  reference.a[k], reference.f_d[k], meas.w_e,
                                  None if truth is None else truth.dx)
        except (np.linalg.LinAlgError, ArithmeticError, TaskError) as exc:
            # singular (undamped) or overflowed: a fault of this run, its samples kept
            fault = SimulationFault("numerical_failure", float(t), f"the controller failed "
                                    f"({exc}); the arm is at a singularity (raise "
                                    "task.singularity.max_damping) or the state blew up",
                                    {"q": q.tolist(), "dq": dq.tolist()})
            events.append(Event(float(t), fault.kind, fault.values))
            break
        # ... and the torque command within its bounds (saturated if so configured).
        tau, sat, fault = limits.command(t, out.tau)
        if fault is not None:
            events.append(Event(float(t), fault.kind, dict(fault.values, q=q.tolist(),
                                                           dq=dq.tolist())))
            break
        if sat:
            if not saturated:
                over = np.flatnonzero(tau != out.tau)
                events.append(Event(float(t), "torque_saturated", {
                    "joints": [limits.joint_names[i] for i in over],
                    "tau_command": out.tau.tolist(), "limit": limits.tau_limit.tolist()}))
            saturated += 1
        elif saturated:
            events.append(Event(float(t), "torque_saturation_ended", {"samples": saturated}))
            saturated = 0

        f_n = 0.0 if F is _NO_FORCE else float(np.sqrt(F @ F))
        contact = f_n > 0.0
        if in_contact is not None and contact != in_contact:
            events.append(Event(float(t), "contact_made" if contact else "contact_lost",
                                {"f_contact": f_n}))
        in_contact = contact
        if (out.damping > 0) != damped:
            damped = out.damping > 0
            # where: the tool position and the task direction that lost mobility
            U = np.linalg.svd(task.project(state.J))[0]
            events.append(Event(float(t), "singularity_damping_on" if damped
                                else "singularity_damping_off",
                                {"sigma_min": out.sigma_min, "q": q.tolist(),
                                 "p_world": state.p_world_tool.tolist(),
                                 "direction": dict(zip(task.axes, U[:, -1].tolist()))}))

        # Row k: state at t_k, and exact q̈(t_k) under the torque actually applied.
        ddq, d = plant.accel(q, dq, tau, F, Jl)
        p_tool = state.p_world_tool if truth is None else truth.p_world
        rows.append((q, dq, ddq, tau, d, out.tau, Jl.T @ F, p_tool, out, f_n,
                     np.nan if penetration is None else penetration(p_tool), s,
                     None if truth is None else (truth, meas)))
        if k > 0:
            eps_rows.append(controller.last_eps)

        y = integrate_stacked(plant, y, tau, dt, substeps, integrator,
                              k1=np.concatenate([dq, ddq, ds]))
        q, dq, s = y[:n], y[n:2 * n], y[2 * n:]
    else:
        k = N
        # ε of the last interval, from the final velocity.
        if sensors.ideal:
            final = est.state(q, dq)
            dx = task.project(final.J) @ final.dq
            eps_rows.append(controller.measured_eps(TaskSample(None, dx, dx)))
        else:
            F = plant.contact(q, dq, s)[0]
            w_e[:3] = -F
            meas = sensors.measure(N, q, dq, w_e)
            final = est.state(meas.q, meas.dq)
            truth = _true_task(plant.robot, task, q, dq, w_e, reference, N - 1)
            eps_rows.append(controller.measured_eps(TaskSample(
                task.coordinates(final.p_world_tool, final.R_world_tool),
                task.project(final.J) @ final.dq, truth.dx)))

    log = _stack_rows(rows, eps_rows, N, n, m, env.n_states)
    log["x_ref"] = x_ref
    result = SimulationResult(axes=task.axes, force_mask=task.force_mask, t=reference.t.copy(),
                              p_ref=reference.p.copy(), f_d=reference.f_d.copy(),
                              events=events, completed=fault is None, fault=fault, **log)
    return result if fault is None else result.truncated(k)


@dataclass(frozen=True)
class _TrueTask:
    """The true task signals of one sample (logged when the sensors are not ideal)."""

    p_world: np.ndarray  # (3,) tool position, m
    x: np.ndarray        # (m,) task coordinates
    dx: np.ndarray       # (m,) task velocity
    e: np.ndarray        # (m,) x_d − x
    de: np.ndarray       # (m,) ẋ_d − ẋ
    f_e: np.ndarray      # (m,) force of the end-effector on the environment, task axes


def _true_task(robot: RobotModel, task, q: np.ndarray, dq: np.ndarray, w_e: np.ndarray,
               reference: SampledReference, k: int) -> _TrueTask:
    """The task signals of the true state (the controller computes the same from
    the measured one)."""
    J = robot.tool_jacobian(q)  # also places the tool frame
    T = robot.data.oMf[robot.tool_id]
    p, R = T.translation.copy(), T.rotation.copy()
    dx = task.project(J) @ dq
    return _TrueTask(p, task.coordinates(p, R), dx,
                     task.error(p, R, reference.p[k], reference.R[k]),
                     task.project(reference.v[k]) - dx, task.project(w_e))


def _stack_rows(rows: list[tuple], eps_rows: list, N: int, n: int, m: int,
                n_states: int) -> dict:
    """The simulate loop's per-sample records as (N, ...) arrays; rows not
    reached (after a fault) stay NaN."""
    def full(*shape):
        return np.full((N, *shape), np.nan)

    k = len(rows)
    log = dict(q=full(n), dq=full(n), ddq=full(n), tau=full(n), tau_friction=full(n),
               tau_cmd=full(n), tau_contact=full(n), p_world=full(3), x=full(m), dx=full(m),
               e=full(m), de=full(m), dx_ref=full(m), xdd_t=full(m), phi=full(m),
               eps=full(m), x_t=full(m), f_e=full(m), f_contact=full(), penetration=full(),
               env_state=full(n_states), sigma_min=full(), damping=full())
    if k:
        cols = list(zip(*rows))
        for name, col in zip(("q", "dq", "ddq", "tau", "tau_friction", "tau_cmd",
                              "tau_contact", "p_world"), cols[:8]):
            log[name][:k] = col
        outs = cols[8]
        for name in ("x", "dx", "e", "de", "xdd_t", "phi", "x_t", "f_e"):
            log[name][:k] = [getattr(o, name) for o in outs]
        log["dx_ref"][:k] = log["dx"][:k] + log["de"][:k]
        log["sigma_min"][:k] = [o.sigma_min for o in outs]
        log["damping"][:k] = [o.damping for o in outs]
        log["f_contact"][:k] = cols[9]
        log["penetration"][:k] = cols[10]
        if n_states:
            log["env_state"][:k] = cols[11]
        if cols[12][0] is not None:
            # Non-ideal sensors: the logged state is the true one, and the
            # measured one (what the controller used) gets its own arrays.
            pairs = cols[12]
            for name in ("x", "dx", "f_e"):
                log[f"{name}_meas"] = log[name].copy()
            for name in ("x", "dx", "e", "de", "f_e"):
                log[name][:k] = [getattr(tr, name) for tr, _ in pairs]
            log["dx_ref"][:k] = log["dx"][:k] + log["de"][:k]
            log["q_meas"], log["dq_meas"] = full(n), full(n)
            log["q_meas"][:k] = [ms.q for _, ms in pairs]
            log["dq_meas"][:k] = [ms.dq for _, ms in pairs]
    if eps_rows:
        log["eps"][:len(eps_rows)] = eps_rows
    return log
