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
from .environment import Environment
from .errors import SimulationFault, TaskError
from .limits import JointLimits
from .model import Friction, RobotModel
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
        """(F_world (3,), ṡ, J_lin (3, n)): the environment's force on the tool at a state."""
        model, data, fid = self.robot.model, self.robot.data, self.robot.tool_id
        J = pin.computeFrameJacobian(model, data, q, fid, _LWA)  # also places the frame
        Jl = J[:3]
        F, ds = self.environment.force_and_rate(data.oMf[fid].translation, Jl @ dq, s)
        return F, ds, Jl

    def accel(self, q, dq, tau, F, Jl):
        """q̈ (n,) and d(q̇) (n,) under torque tau and contact force F (eq 1)."""
        d = self.friction.torque(dq)
        return pin.aba(self.robot.model, self.robot.data, q, dq, tau - d + Jl.T @ F), d

    def rhs(self, q, dq, s, tau):
        """(q̈, ṡ) at the given state under torque tau."""
        F, ds, Jl = self.contact(q, dq, s)
        return self.accel(q, dq, tau, F, Jl)[0], ds


def _rk4(plant: Plant, q, dq, s, tau, h, k1=None):
    k1v, k1s = plant.rhs(q, dq, s, tau) if k1 is None else k1
    k2q = dq + 0.5 * h * k1v
    k2v, k2s = plant.rhs(q + 0.5 * h * dq, k2q, s + 0.5 * h * k1s, tau)
    k3q = dq + 0.5 * h * k2v
    k3v, k3s = plant.rhs(q + 0.5 * h * k2q, k3q, s + 0.5 * h * k2s, tau)
    k4q = dq + h * k3v
    k4v, k4s = plant.rhs(q + h * k3q, k4q, s + h * k3s, tau)
    q_new = q + h / 6 * (dq + 2 * k2q + 2 * k3q + k4q)
    dq_new = dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    s_new = s + h / 6 * (k1s + 2 * k2s + 2 * k3s + k4s)
    return q_new, dq_new, s_new


def _euler(plant: Plant, q, dq, s, tau, h, k1=None):
    ddq, ds = plant.rhs(q, dq, s, tau) if k1 is None else k1
    return q + h * dq, dq + h * ddq, s + h * ds


INTEGRATORS = {"rk4": _rk4, "euler": _euler}


def integrate(plant: Plant, q, dq, s, tau, dt: float, substeps: int = 1,
              method: str = "rk4", k1=None):
    """Advance (q, dq, s) over dt with tau held, in `substeps` fixed steps.

    k1: the derivative (q̈, ṡ) at the initial state, when already known.
    """
    step = INTEGRATORS[method]
    h = dt / substeps
    for _ in range(substeps):
        q, dq, s = step(plant, q, dq, s, tau, h, k1)
        k1 = None
    return q, dq, s


# Non-finite values are checked for explicitly, every cycle; numpy's overflow
# warnings would only add noise on stderr.
@np.errstate(all="ignore")
def simulate(plant: Plant, controller: HybridImpedanceController, reference: SampledReference,
             q0: np.ndarray, dq0: np.ndarray | None = None, *, substeps: int = 1,
             integrator: str = "rk4", torque_limit: np.ndarray | None = None,
             limits: JointLimits | None = None) -> SimulationResult:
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

    def zeros(*shape):
        return np.full((N, *shape), np.nan)

    log = dict(
        q=zeros(n), dq=zeros(n), ddq=zeros(n), tau=zeros(n), tau_friction=zeros(n),
        tau_contact=zeros(n), tau_cmd=zeros(n), p_world=zeros(3), x=zeros(m), x_ref=zeros(m),
        dx=zeros(m), dx_ref=zeros(m), e=zeros(m), de=zeros(m), xdd_t=zeros(m), phi=zeros(m),
        eps=zeros(m), x_t=zeros(m), f_e=zeros(m), f_contact=zeros(), penetration=zeros(),
        env_state=zeros(env.n_states), sigma_min=zeros(), damping=zeros())
    events: list[Event] = []
    fault = None
    in_contact = None
    damped = False
    saturated = 0  # samples in the current saturation episode
    w_e = np.zeros(6)

    # The reference's own task coordinates (x + e only on translational axes: the
    # rotational error is a log map, not a difference of coordinates).
    log["x_ref"][:] = [task.coordinates(p, R) for p, R in zip(reference.p, reference.R)]
    controller.reset(est.state(q, dq))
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
        state = est.state(q, dq)
        try:
            out = controller.step(state, reference.p[k], reference.R[k], reference.v[k],
                                  reference.a[k], reference.f_d[k], w_e)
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

        f_n = float(np.linalg.norm(F))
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
        log["q"][k], log["dq"][k], log["ddq"][k] = q, dq, ddq
        log["tau"][k], log["tau_friction"][k], log["tau_cmd"][k] = tau, d, out.tau
        log["tau_contact"][k] = Jl.T @ F
        log["p_world"][k] = state.p_world_tool
        log["x"][k], log["dx"][k], log["e"][k], log["de"][k] = out.x, out.dx, out.e, out.de
        log["dx_ref"][k] = out.dx + out.de
        log["xdd_t"][k], log["phi"][k], log["x_t"][k], log["f_e"][k] = \
            out.xdd_t, out.phi, out.x_t, out.f_e
        log["f_contact"][k] = f_n
        log["penetration"][k] = getattr(env, "penetration", lambda p: np.nan)(state.p_world_tool)
        log["env_state"][k] = s
        log["sigma_min"][k], log["damping"][k] = out.sigma_min, out.damping
        if k > 0:
            log["eps"][k - 1] = controller.last_eps

        q, dq, s = integrate(plant, q, dq, s, tau, dt, substeps, integrator, k1=(ddq, ds))
    else:
        k = N
        # ε of the last interval, from the final velocity.
        final = est.state(q, dq)
        log["eps"][N - 1] = controller.measured_eps(task.project(final.J) @ final.dq)

    result = SimulationResult(axes=task.axes, force_mask=task.force_mask, t=reference.t.copy(),
                              p_ref=reference.p.copy(), f_d=reference.f_d.copy(),
                              events=events, completed=fault is None, fault=fault, **log)
    return result if fault is None else result.truncated(k)

