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
from .integrators import (
    flat_retract,
    imex_step,
    implicit_joints,
    linear_terms,
    manifold_retract,
    rk4_step,
)
from .limits import JointLimits
from .model import Friction, RobotModel
from .task import SampledReference

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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
        self.nq = robot.nq  # > n with continuous joints: q is then not a vector of angles
        self.retract = flat_retract if robot.flat else manifold_retract(
            robot.nq, robot.n, lambda q, v, h: pin.integrate(robot.model, q, h * v))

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
        n, nq = self.n, self.nq
        q, dq, s = y[:nq], y[nq:nq + n], y[nq + n:]
        F, ds, Jl = self.contact(q, dq, s)
        out = np.empty(len(y) - nq + n)
        out[:n] = dq
        out[n:2 * n] = self.accel(q, dq, tau, F, Jl)[0]
        out[2 * n:] = ds
        return out


def _rk4(plant: Plant, y, tau, h, k1=None):
    return rk4_step(lambda x: plant.derivative(x, tau), y, h, plant.retract, k1)


def _euler(plant: Plant, y, tau, h, k1=None):
    return plant.retract(y, h, plant.derivative(y, tau) if k1 is None else k1)


def _imex(plant: Plant, y, tau, h, k1=None):
    # integrators.imex_step (ARS(3,4,3)), the friction implicit on the joints that
    # implicit_joints picks at the first step (the start posture)
    split = plant.__dict__.get("_split")
    if split is None or split[0] != h:
        split = plant._split = _split_plants(plant, y, h)
    _, free, law = split
    if free is None:  # no stiff joint: RK4 exactly
        return _rk4(plant, y, tau, h, k1)
    return imex_step(lambda x: free.derivative(x, tau), y, h, plant.nq, plant.n,
                     plant.robot.mass_matrix, law, plant.retract)


def _split_plants(plant: Plant, y, h):
    robot, fr = plant.robot, plant.friction
    q = y[:plant.nq]
    names = list(robot.joint_names) if len(robot.joint_names) == plant.n \
        else [f"q_{k + 1}" for k in range(plant.n)]
    mask = implicit_joints(robot.mass_matrix(q), linear_terms(robot, fr, q, plant.environment),
                           names, h)
    if not mask.any():
        return h, None, None
    keep = (~mask).astype(float)
    b, c = np.broadcast_to(fr.viscous, (plant.n,)), np.broadcast_to(fr.coulomb, (plant.n,))
    free = Plant(robot, Friction(b * keep, c * keep, fr.smoothing_velocity), plant.environment)
    law = Friction(b * mask, c * mask, fr.smoothing_velocity).torque_and_slope
    return h, free, law


INTEGRATORS = {"rk4": _rk4, "euler": _euler, "imex": _imex}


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


def surface_side_event(robot: RobotModel, env: Environment, q: np.ndarray,
                       t: float = 0.0) -> Event | None:
    """A ``surface_faces_away`` warning when a plane's outward normal points away from
    the arm: its shoulder (the origin of its second joint, or first on a one-joint
    arm), at configuration q, lies behind the surface, so the tool pushes towards the
    base (a table normal flipped to −z pushes up against a ceiling). None otherwise."""
    normal, point = getattr(env, "normal", None), getattr(env, "point", None)
    if normal is None or point is None:
        return None
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    shoulder = data.oMi[2 if model.njoints > 2 else 1].translation.copy()
    side = float(np.asarray(normal, float) @ (shoulder - np.asarray(point, float)))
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
        integrator: ``"rk4"``, ``"euler"`` or ``"imex"``
            (:mod:`~hybrid_impedance.integrators`).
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
    n, nq, m, N = plant.n, plant.nq, task.m, len(reference.t)
    angles = plant.robot.angles  # logs and limits are in joint angles (the identity if nq = n)
    q = np.array(plant.robot.configuration(q0), dtype=float)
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
    side = surface_side_event(plant.robot, env, q, float(reference.t[0]))
    if side is not None:
        events.append(side)
    controller.reset(est.state(q, dq))
    y = np.concatenate([q, dq, s])  # the integrator's stacked state
    q, dq, s = y[:nq], y[nq:nq + n], y[nq + n:]
    k = 0
    for k in range(N):
        t = reference.t[k]
        # Every cycle, like a real robot's controller: the measured state
        # within its bounds (and finite) before it is used ...
        fault = limits.check_state(t, angles(q), dq, s)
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
        rows.append((angles(q), dq, ddq, tau, d, out.tau, Jl.T @ F, state.p_world_tool, out, f_n,
                     np.nan if penetration is None else penetration(state.p_world_tool), s))
        if k > 0:
            eps_rows.append(controller.last_eps)

        y = integrate_stacked(plant, y, tau, dt, substeps, integrator,
                              k1=np.concatenate([dq, ddq, ds]))
        q, dq, s = y[:nq], y[nq:nq + n], y[nq + n:]
    else:
        k = N
        # ε of the last interval, from the final velocity.
        final = est.state(q, dq)
        eps_rows.append(controller.measured_eps(task.project(final.J) @ final.dq))

    log = _stack_rows(rows, eps_rows, N, n, m, env.n_states)
    log["x_ref"] = x_ref
    for i in plant.robot.continuous_dofs:  # continuous angles, not wrapped at ±π
        log["q"][:len(rows), i] = np.unwrap(log["q"][:len(rows), i])
    result = SimulationResult(axes=task.axes, force_mask=task.force_mask, t=reference.t.copy(),
                              p_ref=reference.p.copy(), f_d=reference.f_d.copy(),
                              events=events, completed=fault is None, fault=fault, **log)
    return result if fault is None else result.truncated(k)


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
    if eps_rows:
        log["eps"][:len(eps_rows)] = eps_rows
    return log
