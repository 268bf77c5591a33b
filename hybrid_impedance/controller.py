"""Hybrid impedance control with an inverse-dynamics inner loop (§3, eq 10–15).

The controller knows only its own (estimated) model; it never sees the
environment model, only the measured end-effector wrench.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesdd as _dgesdd
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dpotrs as _dpotrs

from .compensators import Compensator
from .errors import ParameterError, TaskError
from .estimators import AccelerationEstimator, IdealAcceleration, TaskSample
from .model import KinematicState, RobotModel
from .task import TaskSpace


@dataclass(frozen=True)
class ImpedanceGains:
    """Diagonal desired impedance per task axis (eq 10, 12), each (m,).

    Attributes:
        Md: desired inertia, kg (kg·m² on rotational axes).
        Bd: desired damping, N·s/m (N·m·s/rad).
        Kd: desired stiffness, N/m (N·m/rad); unused on force axes.
    """

    Md: np.ndarray
    Bd: np.ndarray
    Kd: np.ndarray

    def __post_init__(self):
        for name in ("Md", "Bd", "Kd"):
            v = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            object.__setattr__(self, name, v)
        if not (self.Md.shape == self.Bd.shape == self.Kd.shape):
            raise ParameterError("gains", f"Md, Bd, Kd have different lengths "
                              f"{self.Md.size}, {self.Bd.size}, {self.Kd.size}")
        if np.any(self.Md <= 0) or np.any(self.Bd < 0) or np.any(self.Kd < 0):
            raise ParameterError("gains", "Md must be positive and Bd, Kd non-negative")

    @classmethod
    def critically_damped(cls, Md, Kd) -> ImpedanceGains:
        """Bd = 2 √(Md Kd) per axis (the paper's choice)."""
        Md, Kd = np.asarray(Md, float), np.asarray(Kd, float)
        return cls(Md, 2.0 * np.sqrt(Md * Kd), Kd)


@dataclass(frozen=True)
class NullspaceGains:
    """Joint-space posture impedance acting in the task's null space (redundant arms).

    Attributes:
        q_posture: (nq,) posture to hold: a configuration of the model (its joint
            angles, rad, where the arm has no continuous joint).
        K: (n,) stiffness, N·m/rad.
        B: (n,) damping, N·m·s/rad.
    """

    q_posture: np.ndarray
    K: np.ndarray
    B: np.ndarray


@dataclass(frozen=True)
class SingularityDamping:
    """Damped least squares on the task-space inverse near singularities.

    J_t = U S Vᵀ (task axes: m/rad on translational rows, rad/rad = 1 on
    rotational rows, so a mixed task weighs 1 m like 1 rad). Each singular
    direction i with s_i < ``sigma_threshold`` gets the damping factor

        λ_i² = max_damping² · (1 − (s_i / sigma_threshold)²),

    applied through the mobility A = J_t M̂⁻¹ J_tᵀ, weighted by the inverse
    inertia c_i = v_iᵀ M̂⁻¹ v_i along its joint direction:

        Λ̂ = (A + Σ_i λ_i² c_i u_i u_iᵀ)⁻¹.

    With M̂ = I this is classical damped least squares on J_t (the gain along
    u_i, s_i / (s_i² + λ_i²), peaks at 1/(2 λ) instead of growing like
    1/s_i); the weight c_i keeps λ in the Jacobian's units whatever the
    arm's masses. λ is continuous in s (zero at the threshold), and at an
    exact singularity Λ̂ u_i = u_i / (λ² c_i): bounded torques, at the price of
    a task error along the singular directions only.

    Attributes:
        sigma_threshold: s below which a direction is damped (the Jacobian's unit).
        max_damping: λ at s = 0, in the Jacobian's unit (m/rad, or 1).
    """

    sigma_threshold: float = 0.05
    max_damping: float = 0.05

    def __post_init__(self):
        if not self.sigma_threshold > 0 or not self.max_damping >= 0:
            raise ParameterError("", "sigma_threshold must be positive and "
                                 f"max_damping non-negative, got {self.sigma_threshold}, "
                              f"{self.max_damping}")

    def lambda2(self, sigma: float) -> float:
        """λ² for a singular value σ (0 at and above the threshold)."""
        if sigma >= self.sigma_threshold:
            return 0.0
        return self.max_damping**2 * (1.0 - (sigma / self.sigma_threshold) ** 2)


@dataclass(frozen=True)
class TaskInverse:
    """The dynamically consistent task-space inverse of one state (eq 15's ingredients).

    With A = J_t M̂⁻¹ J_tᵀ (m × m) and the damping D of :class:`SingularityDamping`
    (zero away from singularities):

        Λ̂ = (A + D)⁻¹,   J̄ = M̂⁻¹ J_tᵀ Λ̂,   N̂ = I − J̄ J_t.

    Undamped (λ² = 0), J_t J̄ = I, N̂ is idempotent, J_t N̂ = 0 and
    J_t M̂⁻¹ N̂ᵀ = 0: torques N̂ᵀ τ_0 cause no task acceleration.

    Λ̂ is kept as the Cholesky factor of A + D (LAPACK ``dpotrf``): a control
    step solves with it instead of forming the inverse.

    Attributes:
        chol: (m, m) upper Cholesky factor of A + D.
        M_inv_Jt: (n, m) M̂⁻¹ J_tᵀ.
        sigma_min: smallest singular value of J_t.
        damping: λ² of the smallest singular direction (0 away from singularities).
    """

    chol: np.ndarray
    M_inv_Jt: np.ndarray
    sigma_min: float
    damping: float

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Λ̂ b for b (m,) or (m, k)."""
        return _dpotrs(self.chol, b)[0]

    @property
    def Lambda(self) -> np.ndarray:
        """(m, m) task-space inertia Λ̂ (kg, kg·m² on rotational rows)."""
        return self.solve(np.eye(len(self.chol)))

    @property
    def J_bar(self) -> np.ndarray:
        """(n, m) dynamically consistent generalized inverse M̂⁻¹ J_tᵀ Λ̂."""
        return self.M_inv_Jt @ self.Lambda

    def nullspace_projector(self, J_t: np.ndarray) -> np.ndarray:
        """(n, n) N̂ = I − J̄ J_t (N̂ᵀ maps joint torques into the null space)."""
        return np.eye(len(self.M_inv_Jt)) - self.J_bar @ J_t

    def nullspace_torque(self, J_t: np.ndarray, tau0: np.ndarray) -> np.ndarray:
        """N̂ᵀ τ_0 = τ_0 − J_tᵀ Λ̂ J_t M̂⁻¹ τ_0, without forming N̂."""
        return tau0 - J_t.T @ self.solve(self.M_inv_Jt.T @ tau0)


def task_inverse(J_t: np.ndarray, M: np.ndarray, damping: SingularityDamping,
                 M_inv: np.ndarray | None = None) -> TaskInverse:
    """The damped, dynamically consistent inverse of J_t (m × n) under inertia M (n × n).

    Args:
        M_inv: M⁻¹ when already known (:attr:`KinematicState.M_inv`).

    Raises:
        TaskError: J_t is singular and the damping is off.
    """
    if M_inv is None:
        M_inv = np.linalg.inv(M)
    # LAPACK directly: numpy's wrappers cost several µs a call on these tiny matrices
    sigma = float(_dgesdd(J_t, compute_uv=0)[1][-1])
    MJt = M_inv @ J_t.T
    A = J_t @ MJt
    lam2 = damping.lambda2(sigma)
    if lam2:
        # the directions to damp (rare: only below the threshold is the full SVD needed)
        U, s, Vt = np.linalg.svd(J_t, full_matrices=False)
        for i in np.flatnonzero(s < damping.sigma_threshold):
            c = Vt[i] @ M_inv @ Vt[i]
            A += damping.lambda2(s[i]) * c * np.outer(U[:, i], U[:, i])
    chol, info = _dpotrf(A)
    if info != 0:
        raise TaskError(f"the task Jacobian is singular (smallest singular value {sigma:.3g}) "
                        "and the singularity damping is off; set task.singularity."
                        "max_damping > 0")
    return TaskInverse(chol, MJt, sigma, lam2)


@dataclass
class ControlOutput:
    """What one control step computed (all in task-vector order, (m,) unless noted).

    Attributes:
        tau: (n,) commanded joint torques, N·m (eq 15 in joint space).
        x: task coordinates of the tool.
        dx: task velocity J_task q̇.
        e: x_d − x (eq 12; on force axes, informational).
        de: ẋ_d − ẋ.
        xdd_t: target acceleration of eq 14 (before Φ).
        phi: compensator output Φ.
        x_t: target position, the double integral of ẍ_t.
        f_e: measured force of the end-effector on the environment, task axes.
        sigma_min: smallest singular value of the task Jacobian.
        damping: λ² of the smallest singular direction (0 away from singularities).
    """

    tau: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    e: np.ndarray
    de: np.ndarray
    xdd_t: np.ndarray
    phi: np.ndarray
    x_t: np.ndarray
    f_e: np.ndarray
    sigma_min: float
    damping: float


class HybridImpedanceController:
    """Outer hybrid impedance law (eq 11, 13, 14) and inner inverse dynamics (eq 15).

    Joint torques (eq 15 mapped to joint space, with the dynamically
    consistent inverse so that redundant arms are covered too):

        τ = J_tᵀ Λ̂ (ẍ_t + Φ − J̇_t q̇) + ĥ + Jᵀ w_e + N̂ᵀ τ_0,
        Λ̂ = (J_t M̂⁻¹ J_tᵀ + D)⁻¹,  N̂ᵀ = I − J_tᵀ Λ̂ J_t M̂⁻¹,

    D the damping near singularities (:class:`SingularityDamping`, zero elsewhere).

    For a square, non-singular J_t this is exactly M̂ J_t⁻¹(ẍ* − J̇q̇) + ĥ + Jᵀf_e.

    Args:
        model: the controller's estimate of the arm (M̂, ĥ, J).
        task: task frame and axis selection.
        gains: impedance parameters, one per task axis.
        compensator: Φ; learns from ε after every interval.
        dt: control period, s (for the measured acceleration and x_t).
        nullspace: posture impedance for redundant arms (None: τ_0 = 0).
        damping: singularity handling.
        acceleration: the estimator of the task acceleration in ε (default:
            :class:`~hybrid_impedance.estimators.IdealAcceleration`, the exact
            mean acceleration of the true velocity).
    """

    def __init__(self, model: RobotModel, task: TaskSpace, gains: ImpedanceGains,
                 compensator: Compensator, dt: float, *,
                 nullspace: NullspaceGains | None = None,
                 damping: SingularityDamping | None = None,
                 acceleration: AccelerationEstimator | None = None):
        m = task.m
        if gains.Md.shape != (m,):
            raise ParameterError("gains", f"{gains.Md.size} gains for {m} task axes "
                                 f"{list(task.axes)}")
        if compensator.m != m:
            raise ParameterError("compensator", f"compensator has {compensator.m} outputs, "
                              f"the task has {m} axes")
        if m > model.n:
            raise ParameterError("task", f"{m} task axes {list(task.axes)} but the arm has only "
                              f"{model.n} joints")
        self.model = model
        self.task = task
        self.gains = gains
        self.compensator = compensator
        self.dt = float(dt)
        self.nullspace = nullspace
        self.damping = damping or SingularityDamping()
        self.acceleration = acceleration or IdealAcceleration(dt)
        self._force = task.force_mask
        self._imp = ~self._force
        self._Md_inv = 1.0 / gains.Md
        self._Fm = self._force.astype(float)
        self._MdI = gains.Md * self._imp
        self._BdI = gains.Bd * self._imp
        self._KdI = gains.Kd * self._imp
        self._started = False

    def reset(self, state: KinematicState) -> None:
        """Start a run at the given state: x_t = x, ẋ_t = ẋ, compensator reset."""
        task = self.task
        self._x_t = task.coordinates(state.p_world_tool, state.R_world_tool)
        self._dx_t = task.project(state.v_world_tool)
        self._xdd_prev = np.zeros(task.m)
        self.compensator.reset(self._x_t)
        self._started = False
        self.last_eps = np.zeros(task.m)

    def measured_eps(self, sample: TaskSample) -> np.ndarray:
        """ε of the interval that ends now (eq 18, 20): ẍ_t − ẍ.

        ẍ comes from the acceleration estimator (the ideal one: the finite
        difference of the true task velocity over the interval, its exact mean).
        """
        return self._xdd_prev - self.acceleration.update(sample)

    def step(self, state: KinematicState, p_ref: np.ndarray, R_ref: np.ndarray,
             v_ref: np.ndarray, a_ref: np.ndarray, f_d: np.ndarray,
             w_e: np.ndarray, dx_true: np.ndarray | None = None) -> ControlOutput:
        """One control step.

        Args:
            state: measured state, computed with the controller's model.
            p_ref, R_ref: reference tool pose in world.
            v_ref, a_ref: (6,) reference twist and its derivative, world axes.
            f_d: (m,) desired end-effector force in task axes (force rows used).
            w_e: (6,) measured wrench of the end-effector on the environment,
                world axes at the tool (from the wrist sensor).
            dx_true: (m,) the true task velocity, for the ideal acceleration
                oracle only (None: the measured one is the true one).
        """
        task, g = self.task, self.gains
        J_t = task.project(state.J)
        dx = J_t @ state.dq
        x = task.coordinates(state.p_world_tool, state.R_world_tool)
        e = task.error(state.p_world_tool, state.R_world_tool, p_ref, R_ref)
        v_t = task.project(v_ref)
        de = v_t - dx
        f_e = task.project(w_e)

        # eq 11 on force rows, M_d ẍ + B_d ẋ = f_d − f_e, and eq 13 on impedance
        # rows, ẍ_d + M_d⁻¹ (B_d ė + K_d e), as one masked expression (no fancy
        # indexing in the hot path): M_d ẍ_t = −B_d ẋ + F (f_d − f_e) + I (M_d ẍ_d
        # + B_d ẋ_d + K_d e), with F, I the 0/1 masks of the two subspaces.
        xdd_t = self._Md_inv * (self._Fm * (f_d - f_e) + self._MdI * task.project(a_ref)
                                + self._BdI * v_t + self._KdI * e - g.Bd * dx)
        comp = self.compensator
        sample = TaskSample(x, dx, dx if dx_true is None else dx_true)
        if self._started:
            eps = self.measured_eps(sample)  # eq 21, for the interval just ended
            comp.update(eps)              # eq 22–26
            self.last_eps = eps
            # x_t: double integral of ẍ_t over the interval just ended
            # (dt * dt, not dt**2: a float's ** raises OverflowError for a huge dt)
            self._x_t = self._x_t + self.dt * self._dx_t \
                + 0.5 * (self.dt * self.dt) * self._xdd_prev
            self._dx_t = self._dx_t + self.dt * self._xdd_prev
        else:
            self.acceleration.reset(sample)
        self._started = True
        phi = comp.output(self._x_t)

        tau, sigma, lam2 = self._inverse_dynamics(state, J_t, xdd_t + phi, w_e)
        self._xdd_prev = xdd_t
        return ControlOutput(tau=tau, x=x, dx=dx, e=e, de=de, xdd_t=xdd_t, phi=phi.copy(),
                             x_t=self._x_t.copy(), f_e=f_e, sigma_min=sigma, damping=lam2)

    def _inverse_dynamics(self, state: KinematicState, J_t: np.ndarray,
                          xdd_star: np.ndarray, w_e: np.ndarray):
        """Eq 15 in joint space with a damped, dynamically consistent inverse."""
        inv = task_inverse(J_t, state.M, self.damping, state.M_inv)
        F_task = inv.solve(xdd_star - self.task.project(state.Jdot_dq))
        tau = J_t.T @ F_task + state.h + state.J.T @ w_e
        ns = self.nullspace
        if ns is not None:
            tau0 = ns.K * self.model.difference(state.q, ns.q_posture) - ns.B * state.dq
            # N̂ᵀ τ_0: no effect on the task acceleration
            tau += inv.nullspace_torque(J_t, tau0)
        return tau, inv.sigma_min, inv.damping
