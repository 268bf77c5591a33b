"""The simulation loop: a plant advanced under held torque, a controller sampled.

The plant (:mod:`hybrid_impedance.plants`: ours on Pinocchio, MuJoCo, or any
object behind the :class:`~hybrid_impedance.plants.Plant` protocol) is the
true arm in contact with its environment; the controller sees only its own
model estimate and what the plant's sensors return. Torque is held between
control samples (zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .controller import HybridImpedanceController
from .errors import SimulationFault, TaskError
from .estimators import TaskSample
from .limits import JointLimits
from .model import RobotModel
from .plants import Plant
from .sensors import Sensors, SensorSpec, true_task
from .task import SampledReference, TaskSpace

__all__ = ["Event", "SimulationResult", "simulate"]


@dataclass(frozen=True)
class Event:
    """Something that happened during a run.

    Attributes:
        t: time, s.
        kind: ``contact_lost``, ``contact_made``, ``surface_faces_away`` (a
            warning: the surface's normal points away from the arm's base side),
            ``singularity_damping_on``,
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
        return SimulationResult(**out)  # type: ignore[arg-type]


def surface_side_event(robot: RobotModel, task: TaskSpace, q: np.ndarray,
                       t: float = 0.0) -> Event | None:
    """A ``surface_faces_away`` warning when the surface faces away from the arm.

    The task frame's z axis points into the surface from its origin on it; when
    the arm's shoulder (the origin of its second joint, or first on a one-joint
    arm) at configuration q lies behind the surface, the tool pushes towards
    the base (a table normal flipped to −z pushes up against a ceiling).

    Returns:
        The event, or None when the shoulder is in front of the surface.
    """
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    shoulder = data.oMi[2 if model.njoints > 2 else 1].translation.copy()
    normal = -task.R_world_task[:, 2]  # outward, towards free space
    side = float(normal @ (shoulder - task.p_world_task))
    if side >= 0.0:
        return None
    return Event(float(t), "surface_faces_away", {
        "message": f"wall.normal {np.round(normal, 4).tolist()} points away from the arm: "
                   f"its shoulder at {np.round(shoulder, 4).tolist()} m is {-side * 1e3:.1f} mm "
                   "behind the surface, so the tool pushes towards the base (e.g. up against "
                   "a ceiling); flip wall.normal if the arm stands in front of the surface",
        "shoulder": shoulder.tolist(), "distance_behind": -side})


# Non-finite values are checked for explicitly, every cycle; numpy's overflow
# warnings would only add noise on stderr.
@np.errstate(all="ignore")
def simulate(plant: Plant, controller: HybridImpedanceController, reference: SampledReference,
             q0: np.ndarray, dq0: np.ndarray | None = None, *,
             torque_limit: np.ndarray | None = None,
             limits: JointLimits | None = None,
             sensors: Sensors | None = None) -> SimulationResult:
    """Run the closed loop over the reference's time grid.

    Per control sample t_k: ``plant.sense()`` (the state and the wrist
    wrench), the controller's step on its own estimate, the torque limits,
    then ``plant.advance(tau, dt)``. Nothing else of the plant is used.

    Args:
        plant: the true arm and its environment, behind the
            :class:`~hybrid_impedance.plants.Plant` protocol.
        controller: the controller (with its own model estimate).
        reference: references on the control grid; its spacing must equal
            the controller's dt.
        q0, dq0: initial joint state: angles (n,) or a configuration (nq,) of
            the controller's model, and velocities (n,) (dq0 defaults to zero).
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
    est = controller.model
    n, m, N = plant.n, task.m, len(reference.t)
    # The plant protocol speaks joint angles (n,); Pinocchio's model takes a
    # configuration (nq,) where the arm has continuous joints.
    config = est.configuration
    q = np.array(config(q0), dtype=float)
    dq = np.zeros(n) if dq0 is None else np.array(dq0, dtype=float)
    if limits is None:
        names = tuple(plant.joint_names)
        limits = JointLimits.unbounded(n, names if len(names) == n else None,
                                       torque_limit, "none" if torque_limit is None
                                       else "saturate")

    # Per-sample records are kept as references in a list (cheaper than row
    # writes into preallocated arrays from Python) and stacked once at the end.
    rows: list[tuple] = []
    eps_rows: list[np.ndarray] = []
    events: list[Event] = []
    fault = None
    in_contact = None
    damped = False
    saturated = 0  # samples in the current saturation episode

    # The reference's own task coordinates (x + e only on translational axes: the
    # rotational error is a log map, not a difference of coordinates).
    x_ref = np.array([task.coordinates(p, R) for p, R in zip(reference.p, reference.R)])
    side = surface_side_event(est, task, q, float(reference.t[0]))
    if side is not None:
        events.append(side)
    controller.reset(est.state(q, dq))
    plant.reset(est.angles(q), dq)
    if sensors is None:
        sensors = Sensors(SensorSpec(), n, dt)
    sensors.reset()
    k = 0
    for k in range(N):
        t = reference.t[k]
        # The sensors at this instant: joint state and the wrist wrench f_e.
        meas = plant.sense()
        q, dq = meas.q, meas.dq
        # Every cycle, like a real robot's controller: the measured state
        # within its bounds (and finite) before it is used ...
        fault = limits.check_state(t, q, dq, meas.env_state)
        if fault is not None:
            events.append(Event(float(t), fault.kind, fault.values))
            break
        # What the controller is given (the very arrays with ideal sensors); with
        # other sensors the true task signals are logged beside (model kinematics).
        sensed = sensors.measure(k, q, dq, meas.wrench)
        truth = None if sensors.ideal else true_task(est, task, config(q), dq, meas.wrench,
                                                     reference, k)
        state = est.state(config(sensed.q), sensed.dq)
        try:
            out = controller.step(state, reference.p[k], reference.R[k], reference.v[k],
                                  reference.a[k], reference.f_d[k], sensed.w_e,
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

        f_n = meas.f_contact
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

        # Hold tau over [t_k, t_k+1]; row k: state at t_k, and the plant's exact
        # q̈(t_k) under the torque actually applied.
        step = plant.advance(tau, dt)
        rows.append((q, dq, step.ddq, tau, step.tau_friction, out.tau, meas.tau_contact,
                     state.p_world_tool if truth is None else truth.p_world, out, f_n,
                     meas.penetration, meas.env_state, None if truth is None else (truth, sensed)))
        if k > 0:
            eps_rows.append(controller.last_eps)
    else:
        k = N
        # ε of the last interval, from the final velocity.
        last = plant.sense()
        if sensors.ideal:
            final = est.state(config(last.q), last.dq)
            dx = task.project(final.J) @ final.dq
            x = task.coordinates(final.p_world_tool, final.R_world_tool)
            eps_rows.append(controller.measured_eps(TaskSample(x, dx, dx)))
        else:
            sensed = sensors.measure(N, last.q, last.dq, last.wrench)
            truth = true_task(est, task, config(last.q), last.dq, last.wrench, reference, N - 1)
            final = est.state(config(sensed.q), sensed.dq)
            eps_rows.append(controller.measured_eps(TaskSample(
                task.coordinates(final.p_world_tool, final.R_world_tool),
                task.project(final.J) @ final.dq, truth.dx)))

    log = _stack_rows(rows, eps_rows, N, n, m, plant.n_env_states)
    log["x_ref"] = x_ref
    for i in est.continuous_dofs:  # continuous angles, not wrapped at ±π
        log["q"][:len(rows), i] = np.unwrap(log["q"][:len(rows), i])
    result = SimulationResult(axes=task.axes, force_mask=task.force_mask, t=reference.t.copy(),
                              p_ref=reference.p.copy(), f_d=reference.f_d.copy(),
                              events=events, completed=fault is None, fault=fault, **log)
    return result if fault is None else result.truncated(k)


def _stack_rows(rows: list[tuple], eps_rows: list, N: int, n: int, m: int,
                n_states: int) -> dict:
    """The simulate loop's per-sample records as (N, ...) arrays.

    Rows not reached (after a fault) stay NaN.
    """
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
