"""The simulation loop: a plant advanced under held torque, a controller sampled.

The plant (:mod:`hybrid_impedance.plants`: ours on Pinocchio, MuJoCo, or any
object behind the :class:`~hybrid_impedance.plants.Plant` protocol) is the
true arm in contact with its environment; the controller sees only its own
model estimate and what the plant's sensors return. Torque is held between
control samples (zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.controller import HybridImpedanceController
from ..control.estimators import TaskSample
from ..control.task import SampledReference
from ..errors import SimulationFault, TaskError
from ..kernels import control as _kc
from ..plants import Plant
from .compiled import compiled_loop as _compiled_loop
from .events import Event, logged_events, surface_side_event
from .limits import JointLimits
from .sensors import Sensor, Sensors, SensorSpec, true_task

__all__ = ["Event", "SimulationResult", "simulate"]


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


# Non-finite values are checked for explicitly, every cycle; numpy's overflow
# warnings would only add noise on stderr.
@np.errstate(all="ignore")
def simulate(plant: Plant, controller: HybridImpedanceController, reference: SampledReference,
             q0: np.ndarray, dq0: np.ndarray | None = None, *,
             torque_limit: np.ndarray | None = None,
             limits: JointLimits | None = None,
             sensors: Sensor | None = None) -> SimulationResult:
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

    # The controller writes its record of step k into row k of `ctrl` (τ, x, ẋ, e,
    # ė, ẍ_t, Φ, x_t, f_e, σ_min, λ²); the plant's readings are kept as references
    # in a list and stacked once at the end (cheaper than row writes from Python).
    ctrl = np.full((N, n + 8 * m + 2), np.nan)
    eps = np.full((N, m), np.nan)
    p_tool = np.full((N, 3), np.nan)
    ref = np.hstack([reference.p, reference.v, reference.a, reference.f_d]).astype(float)
    rows: list[tuple] = []
    events: list[Event] = []

    # The reference's own task coordinates (x + e only on translational axes: the
    # rotational error is a log map, not a difference of coordinates).
    x_ref = task.coordinates_batch(reference.p, reference.R)
    side = surface_side_event(est, task, q, float(reference.t[0]))
    if side is not None:
        events.append(side)
    controller.reset(est.state(q, dq))
    plant.reset(est.angles(q), dq)
    if sensors is None:
        sensors = Sensors(SensorSpec(), n, dt)
    sensors.reset()
    ideal = sensors.ideal
    fast = _compiled_loop(plant, controller, ideal)
    if fast is not None:
        k, fault, fault_values, q_sensed = fast(reference.t, reference.R, ref, ctrl, eps,
                                                p_tool, rows, limits)
    else:
        k, fault, fault_values, q_sensed = _loop(plant, controller, sensors, reference, ref,
                                                 ctrl, eps, p_tool, rows, limits)
    if fault is None:
        # ε of the last interval, from the final velocity.
        last = plant.sense()
        if ideal:
            final = est.state(config(last.q), last.dq)
            dx = task.project(final.J) @ final.dq
            x = task.coordinates(final.p_world_tool, final.R_world_tool)
            eps[N - 1] = controller.measured_eps(TaskSample(x, dx, dx))
        else:
            sensed = sensors.measure(N, last.q, last.dq, last.wrench)
            truth = true_task(est, task, config(last.q), last.dq, last.wrench, reference, N - 1)
            final = est.state(config(sensed.q), sensed.dq)
            eps[N - 1] = controller.measured_eps(TaskSample(
                task.coordinates(final.p_world_tool, final.R_world_tool),
                task.project(final.J) @ final.dq, truth.dx))

    log = _stack_rows(rows, ctrl, eps, p_tool, n, m, plant.n_env_states)
    log["x_ref"] = x_ref
    j = len(rows)

    def kinematics(i):  # where the singularity damping switched: the controller's view
        st = est.state(config(q_sensed[i]), log["dq_meas" if not ideal else "dq"][i])
        return task.project(st.J), st.p_world_tool, log["q"][i], task.axes

    events += logged_events(reference.t[:j], log["f_contact"][:j], log["tau"][:j],
                            log["tau_cmd"][:j], log["damping"][:j], log["sigma_min"][:j],
                            limits.joint_names, limits.tau_limit, kinematics)
    if fault is not None:
        events.append(Event(float(fault.time), fault.kind, fault_values))
    for i in est.continuous_dofs:  # continuous angles, not wrapped at ±π
        log["q"][:len(rows), i] = np.unwrap(log["q"][:len(rows), i])
    result = SimulationResult(axes=task.axes, force_mask=task.force_mask, t=reference.t.copy(),
                              p_ref=reference.p.copy(), f_d=reference.f_d.copy(),
                              events=events, completed=fault is None, fault=fault, **log)
    return result if fault is None else result.truncated(k)


def _loop(plant: Plant, controller: HybridImpedanceController, sensors: Sensor,
          reference: SampledReference, ref: np.ndarray, ctrl: np.ndarray, eps: np.ndarray,
          p_tool: np.ndarray, rows: list, limits: JointLimits):
    """The closed loop through the plant protocol: any plant, sensors, estimator, compensator.

    Returns:
        (the sample reached, the fault or None, its event's values, the joint angles the
        controller used per row).
    """
    est, task, dt, n = controller.model, controller.task, controller.dt, plant.n
    config, ideal = est.configuration, sensors.ideal
    used: list[np.ndarray] = []
    for k in range(len(reference.t)):
        t = reference.t[k]
        # The sensors at this instant: joint state and the wrist wrench f_e.
        meas = plant.sense()
        q, dq = meas.q, meas.dq
        # Every cycle, like a real robot's controller: the measured state
        # within its bounds (and finite) before it is used ...
        fault = limits.check_state(t, q, dq, meas.env_state)
        if fault is not None:
            return k, fault, fault.values, used
        # What the controller is given (the very arrays with ideal sensors); with
        # other sensors the true task signals are logged beside (model kinematics).
        if ideal:
            truth, sensed, q_c, w_e = None, None, q, meas.wrench
            state = est.state(config(q), dq, copy=False)
        else:
            sensed = sensors.measure(k, q, dq, meas.wrench)
            truth = true_task(est, task, config(q), dq, meas.wrench, reference, k)
            q_c, w_e = sensed.q, sensed.w_e
            state = est.state(config(sensed.q), sensed.dq, copy=False)
        out = ctrl[k]
        try:
            controller.step_into(out, state, ref[k], reference.R[k], w_e,
                                 None if truth is None else truth.dx)
        except (np.linalg.LinAlgError, ArithmeticError, TaskError) as exc:
            fault = _numerical_failure(t, exc, q, dq)
            return k, fault, fault.values, used
        p_tool[k] = state.p_world_tool if truth is None else truth.p_world
        if k > 0:
            eps[k - 1] = controller._eps
        # ... and the torque command within its bounds (saturated if so configured).
        tau, _, fault = limits.command(t, out[:n])
        if fault is not None:
            return k, fault, dict(fault.values, q=q.tolist(), dq=dq.tolist()), used
        # Hold tau over [t_k, t_k+1]; row k: state at t_k, and the plant's exact
        # q̈(t_k) under the torque actually applied.
        rows.append((meas, plant.advance(tau, dt), tau,
                     None if truth is None else (truth, sensed)))
        used.append(q_c)
    return len(reference.t), None, None, used


def _numerical_failure(t: float, exc: Exception, q: np.ndarray, dq: np.ndarray) -> SimulationFault:
    """The controller failed: singular (undamped) or overflowed; the run's samples are kept."""
    return SimulationFault("numerical_failure", float(t), f"the controller failed ({exc}); the "
                           "arm is at a singularity (raise task.singularity.max_damping) or "
                           "the state blew up", {"q": np.asarray(q).tolist(),
                                                 "dq": np.asarray(dq).tolist()})


def _stack_rows(rows: list[tuple], ctrl: np.ndarray, eps: np.ndarray, p_tool: np.ndarray,
                n: int, m: int, n_states: int) -> dict:
    """The simulate loop's per-sample records as (N, ...) arrays.

    Rows not reached (after a fault) stay NaN.
    """
    N = len(ctrl)

    def full(*shape):
        return np.full((N, *shape), np.nan)

    k = len(rows)
    log = dict(q=full(n), dq=full(n), ddq=full(n), tau=full(n), tau_friction=full(n),
               tau_contact=full(n), f_contact=full(), penetration=full(),
               env_state=full(n_states), p_world=p_tool, eps=eps, tau_cmd=ctrl[:, :n].copy())
    for i, name in enumerate(_kc.OUT_FIELDS):
        log[name] = ctrl[:, n + i * m:n + (i + 1) * m].copy()
    log["sigma_min"], log["damping"] = ctrl[:, -2].copy(), ctrl[:, -1].copy()
    if k:
        meas, steps, taus, pairs = zip(*rows)
        # one np.array of equal-shape arrays: cheaper than a slice assignment from a list
        for name in ("q", "dq", "tau_contact") + (("env_state",) if n_states else ()):
            log[name][:k] = np.array([getattr(r, name) for r in meas])
        log["f_contact"][:k] = np.fromiter((r.f_contact for r in meas), float, k)
        log["penetration"][:k] = np.fromiter((r.penetration for r in meas), float, k)
        log["ddq"][:k] = np.array([s.ddq for s in steps])
        log["tau_friction"][:k] = np.array([s.tau_friction for s in steps])
        log["tau"][:k] = np.array(taus)
    log["dx_ref"] = log["dx"] + log["de"]
    if k and pairs[0] is not None:
        # Non-ideal sensors: the logged state is the true one, and the
        # measured one (what the controller used) gets its own arrays.
        for name in ("x", "dx", "f_e"):
            log[f"{name}_meas"] = log[name].copy()
        for name in ("x", "dx", "e", "de", "f_e"):
            log[name][:k] = [getattr(tr, name) for tr, _ in pairs]
        log["dx_ref"][:k] = log["dx"][:k] + log["de"][:k]
        log["q_meas"], log["dq_meas"] = full(n), full(n)
        log["q_meas"][:k] = [ms.q for _, ms in pairs]
        log["dq_meas"][:k] = [ms.dq for _, ms in pairs]
    return log
