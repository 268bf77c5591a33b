"""Hybrid impedance control with an inverse-dynamics inner loop (§3, eq 10–15).

The controller knows only its own (estimated) model; it never sees the
environment model, only the measured end-effector wrench.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import CompensatorError, ParameterError, TaskError
from ..kernels import codes as _codes
from ..kernels import compensators as _kcomp
from ..kernels import control as _kc
from ..kernels import passivity as _kpass
from ..kernels.memory import address
from ..kernels.records import INPUT, STEP, STEP_TASK_FIELDS
from ..robot.model import KinematicState, RobotModel
from .compensators import Compensator, CompensatorInput
from .compensators.base import CompileContext, CompiledForm, python_path_forced
from .estimators import AccelerationEstimator, FiniteDifference, IdealAcceleration, TaskSample
from .passivity import PassivityLayers, python_layers_forced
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
        return float(_kc.lambda2(float(sigma), float(self.sigma_threshold),
                                 float(self.max_damping)))


@dataclass(frozen=True)
class TaskInverse:
    """The dynamically consistent task-space inverse of one state (eq 15's ingredients).

    With A = J_t M̂⁻¹ J_tᵀ (m × m) and the damping D of :class:`SingularityDamping`
    (zero away from singularities):

        Λ̂ = (A + D)⁻¹,   J̄ = M̂⁻¹ J_tᵀ Λ̂,   N̂ = I − J̄ J_t.

    Undamped (λ² = 0), J_t J̄ = I, N̂ is idempotent, J_t N̂ = 0 and
    J_t M̂⁻¹ N̂ᵀ = 0: torques N̂ᵀ τ_0 cause no task acceleration.

    Λ̂ is kept as the lower Cholesky factor of A + D: a control step solves
    with it instead of forming the inverse
    (:func:`hybrid_impedance.kernels.control.task_inverse`, which the control
    step calls too).

    Attributes:
        chol: (m, m) lower Cholesky factor L of A + D (L Lᵀ = A + D).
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
        b = np.asarray(b, dtype=float)
        cols = b.reshape(len(b), -1).T.copy()  # one right-hand side per row
        for col in cols:
            _kc.cholesky_solve(self.chol, col, col)
        return cols.T.reshape(b.shape)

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


def task_inverse(J_t: np.ndarray, M: np.ndarray, damping: SingularityDamping) -> TaskInverse:
    """The damped, dynamically consistent inverse of J_t (m × n) under inertia M (n × n).

    Raises:
        TaskError: J_t is singular and the damping is off.
    """
    J_t = np.ascontiguousarray(J_t, dtype=float)
    m, n = J_t.shape
    LM, MJt, LA = np.empty((n, n)), np.empty((n, m)), np.empty((m, m))
    sigma, lam2, ok = _kc.task_inverse(J_t, np.asarray(M, dtype=float),
                                       damping.sigma_threshold, damping.max_damping,
                                       LM, MJt, LA)
    if not ok:
        raise singular_jacobian_error(sigma)
    return TaskInverse(LA, MJt, sigma, lam2)


# bound once: step_into calls one of them every step
_control_step_at, _control_step_live = _kc.control_step_at, _kc.control_step_live
_ESTIMATE, _SAMPLE, _KIND = _kc.COUNTS_F.estimate, _kc.COUNTS_F.sample, _kc.COUNTS_F.kind
#: The header's kind when the compensator has no compiled form (it runs from Python).
_PYTHON = -2


def singular_jacobian_error(sigma: float) -> TaskError:
    """The error of a singular task Jacobian (smallest singular value sigma) without damping."""
    return TaskError(f"the task Jacobian is singular (smallest singular value {sigma:.3g}) "
                     "and the singularity damping is off; set task.singularity."
                     "max_damping > 0")


@dataclass
class ControlOutput:
    """What one control step computed (all in task-vector order, (m,) unless noted).

    Attributes:
        tau: (n,) commanded joint torques, N·m (eq 15 in joint space).
        x: task coordinates of the tool.
        dx: task velocity J_task q̇.
        e: x_d − x (eq 12; on force axes, informational).
        de: ẋ_d − ẋ.
        xdd_t: target acceleration of eq 14 (before Φ; with passivity layers, their
            rewritten force rows, :mod:`~hybrid_impedance.control.passivity`).
        phi: compensator output Φ (scaled by the energy tank's α when it is on).
        x_t: target position, the double integral of ẍ_t.
        f_e: measured force of the end-effector on the environment, task axes.
        sigma_min: smallest singular value of the task Jacobian.
        damping: λ² of the smallest singular direction (0 away from singularities).
        eps: ε of the interval that ended at this step (eq 18, 20; zero at the first).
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
    eps: np.ndarray | None = None


@dataclass(frozen=True)
class CompiledController:
    """The controller's compiled pieces, for the simulation loop's fast path.

    The loop computes the controller's model terms with Pinocchio on ``model``
    (as :meth:`~hybrid_impedance.robot.model.RobotModel.state` does), calls the
    compensator's ``terms`` (if any) and runs
    :func:`~hybrid_impedance.kernels.control.control_step` on these arrays, which
    are the controller's and its compensator's own storage.

    Attributes:
        workspace: the float64 workspace :data:`~hybrid_impedance.kernels.control.CONTROL`
            (parameters and the state between steps).
        counts: the int64 header :data:`~hybrid_impedance.kernels.control.COUNTS`.
        compensator: the compensator's compiled form (a built-in kind: the fused
            step dispatches it).
        model: the controller's model estimate (M̂, ĥ, J, J̇q̇).
        prepare: called before each step with (q (n,), R_world_tool (3, 3), R_ref (3, 3))
            when the step needs inputs from Python (Pinocchio's ``log3`` on a task with
            rotational axes, the posture error of a posture impedance); None otherwise.
        record_size: the length of a step's record (:data:`~hybrid_impedance.kernels.
            records.STEP`).
        layers: the passivity layers' workspace (:data:`~hybrid_impedance.kernels.
            passivity.LAYERS`; its flags 0 without a layer).
        layer_log: called once with the run's rows, returns the log the compiled step
            writes the layers' samples into (:meth:`~hybrid_impedance.control.passivity.
            PassivityLayers.compiled_log`); None without a layer.
    """

    workspace: np.ndarray
    counts: np.ndarray
    compensator: CompiledForm
    model: RobotModel
    prepare: Callable[[np.ndarray, np.ndarray, np.ndarray], None] | None
    record_size: int
    layers: np.ndarray
    layer_log: Callable[[int], np.ndarray] | None = None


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
            :class:`~hybrid_impedance.control.estimators.IdealAcceleration`, the exact
            mean acceleration of the true velocity).
        layers: the energy tank and/or oscillation guard acting between the outer
            law and the inverse dynamics (:mod:`~hybrid_impedance.control.passivity`;
            None: neither, the step is exactly eq 11–15).
    """

    def __init__(self, model: RobotModel, task: TaskSpace, gains: ImpedanceGains,
                 compensator: Compensator, dt: float, *,
                 nullspace: NullspaceGains | None = None,
                 damping: SingularityDamping | None = None,
                 acceleration: AccelerationEstimator | None = None,
                 layers: PassivityLayers | None = None):
        m = task.m
        if gains.Md.shape != (m,):
            raise ParameterError("gains", f"{gains.Md.size} gains for {m} task axes "
                                 f"{list(task.axes)}")
        if compensator.m is not None and compensator.m != m:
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
        self.layers = layers
        n = model.n
        force = task.force_mask.astype(float)
        imp = 1.0 - force
        o = self._o = _kc.CONTROL.starts(n, m)
        # the kernels' workspace (kernels.control.CONTROL): parameters, then the state
        W = self._W = np.zeros(o.end)
        C = self._C = np.zeros(_kc.COUNTS.size(), dtype=np.int64)  # its integer header
        kind = type(self.acceleration)
        # ẍ of ε by the kernel itself: the finite difference of the measured ẋ, which is
        # also the ideal oracle's when the measured velocity is the true one
        self._kernel_fd, self._oracle = kind is FiniteDifference, kind is IdealAcceleration
        f = _kc.COUNTS_F
        C[f.n], C[f.m], C[f.nullspace], C[f.kind] = n, m, nullspace is not None, _PYTHON
        _kc.fill_offsets(C, n, m)
        W[o.dt], W[o.sigma], W[o.lambda_max] = (self.dt, self.damping.sigma_threshold,
                                                self.damping.max_damping)
        W[o.P:o.G] = task.P.ravel()
        W[o.G:o.p_task] = np.array([1.0 / gains.Md, force, gains.Md * imp, gains.Bd * imp,
                                    gains.Kd * imp, gains.Bd]).ravel()
        W[o.p_task:o.K_ns] = task.p_world_task
        if nullspace is not None:
            W[o.K_ns:o.B_ns] = nullspace.K
            W[o.B_ns:o.dq_ns] = nullspace.B
        self._dq_ns = W[o.dq_ns:o.x_t]
        self._xdd_prev, self._eps = W[o.xdd_prev:o.dx_prev], W[o.eps:o.input]
        #: the compensators' input record (kernels.records.INPUT), views into W
        self._input = INPUT.views(W[o.input:o.rot], n, m)
        self._rot = W[o.rot:o.R_task]
        W[o.R_task:o.scratch] = task.R_world_task.ravel()
        self._has_rot = any(a.startswith("r") for a in task.axes)
        self._needs_prepare = self._has_rot or nullspace is not None
        self._out = STEP.starts(n, m)
        #: the length of a step's record (:meth:`step_into`'s ``out``)
        self.record_size = int(self._out.end)
        #: the compensator's compiled form for the run (set by reset(); None: Python), and
        #: the addresses of the arrays of the fused step (kernels.control.control_step_at)
        self._table = np.zeros(2 * _kc.A_ARRAYS, dtype=np.int64)
        self._fused: CompiledForm | None = None
        self._fast = self._has_terms = False
        #: the live views (M̂, ĥ, p) whose addresses the table holds (control_step_live)
        self._live: tuple[np.ndarray, ...] = ()
        # the fused step's layers' workspace and log when no layer is on (flags 0), and
        # while step_into runs the layers from Python (they log through PassivityLayers)
        self._no_layers, self._no_log = np.zeros(_kpass.LAYERS.size(0, m)), np.zeros(1)
        self._form: CompiledForm | None = self._compiled_form()
        # a Python compensator's memory of the last sample: q̈_cmd; the torque τ_c
        self._ddq_cmd, self._tau_c = np.zeros(n), np.zeros(n)

    def _compiled_form(self) -> CompiledForm | None:
        """The compensator's compiled form for this run, or None (Python, or forced so)."""
        C = self._C
        if python_path_forced():
            form = None
        else:
            g = self.gains
            form = self.compensator.compiled(CompileContext(
                self.model.n, self.task.m, self.dt, self.model, self.task.force_mask,
                g.Md, g.Bd, g.Kd))
        C[_KIND] = _PYTHON if form is None else form.kind
        # a built-in kind runs inside the fused step, on the arrays of this table
        fused = self._fused = form if form is not None and form.kind != _kcomp.KIND_PLUGIN \
            else None
        if fused is not None:
            T = self._table
            for slot, a in ((_kc.A_CONTROL, self._W), (_kc.A_COUNTS, C),
                            (_kc.A_STATE, fused.state), (_kc.A_PARAMS, fused.params),
                            (_kc.A_AUX, fused.aux), (_kc.A_LAYERS, self._no_layers),
                            (_kc.A_LAYER_LOG, self._no_log)):
                T[slot], T[_kc.A_ARRAYS + slot] = address(a), a.size
            # the model's live views (fixed while its pin.Data lives; taken again at every
            # reset, so that a copy of the controller in another process has its own)
            M, h, p, _ = self.model.live_views()
            if M.flags.f_contiguous:  # (kernels.control.control_step_live transposes it)
                for slot, a in ((_kc.A_MASS, M), (_kc.A_BIAS, h), (_kc.A_TOOL, p)):
                    T[slot], T[_kc.A_ARRAYS + slot] = address(a), a.size
                self._live = (M, h, p)
        # the step takes the fused kernel when no layer runs between its parts (from Python)
        self._fast = fused is not None and self.layers is None
        self._has_terms = form is not None and form.terms is not None
        return form

    def reset(self, state: KinematicState) -> None:
        """Start a run at the given state: x_t = x, ẋ_t = ẋ, compensator reset."""
        task, o, W, C = self.task, self._o, self._W, self._C
        W[o.x_t:o.rot] = 0.0  # the state, and the compensators' input record
        C[_SAMPLE] = 0
        C[_ESTIMATE] = 1 if self._kernel_fd or self._oracle else 0
        W[o.x_t:o.dx_t] = task.coordinates(state.p_world_tool, state.R_world_tool)
        W[o.dx_t:o.xdd_prev] = task.project(state.v_world_tool)
        self.compensator.reset(W[o.x_t:o.dx_t].copy())
        self._form = self._compiled_form()
        self._ddq_cmd[:] = 0.0
        if self.layers is not None:
            self.layers.reset()

    def compiled(self) -> CompiledController | None:
        """The compiled pieces for the loop's fast path, or None.

        Valid until the next :meth:`reset` (the compensator's compiled form is
        taken at reset). None when the compensator has no built-in compiled form
        (it runs from Python, or brings its own kernel, which the controller calls
        between its kernels), the acceleration estimator runs from Python, or the
        model has continuous joints. The passivity layers, when on, run inside the
        compiled step (:func:`~hybrid_impedance.kernels.passivity.layers_compiled`),
        unless their Python path is forced (:func:`~hybrid_impedance.control.passivity.
        python_layers`): then None, and they run from :meth:`_python_step`.
        """
        form, layers = self._form, self.layers
        if form is None or form.kind == _kcomp.KIND_PLUGIN or \
                not (self._kernel_fd or self._oracle) or not self.model.flat or \
                (layers is not None and python_layers_forced()):
            return None
        prepare = self.prepare if self._needs_prepare else None
        if layers is None:
            return CompiledController(self._W, self._C, form, self.model, prepare,
                                      self.record_size, self._no_layers)
        return CompiledController(self._W, self._C, form, self.model, prepare,
                                  self.record_size, layers.workspace, layers.compiled_log)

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

        Raises:
            TaskError: the task Jacobian is singular and the damping is off.
            CompensatorError: the compensator failed.
        """
        out = np.empty(self.record_size)
        ref = np.concatenate([p_ref, v_ref, a_ref, f_d]).astype(float)
        self.step_into(out, state, ref, R_ref, np.asarray(w_e, dtype=float), dx_true)
        return self.record(out)

    def record(self, out: np.ndarray) -> ControlOutput:
        """The :class:`ControlOutput` of a step's record (copies)."""
        o = self._out
        f = {name: out[getattr(o, name):getattr(o, name) + self.task.m].copy()
             for name in STEP_TASK_FIELDS}
        return ControlOutput(tau=out[o.tau:o.x].copy(), sigma_min=float(out[o.sigma_min]),
                             damping=float(out[o.damping]), **f)

    def step_into(self, out: np.ndarray, state: KinematicState, ref: np.ndarray,
                  R_ref: np.ndarray, w_e: np.ndarray,
                  dx_true: np.ndarray | None = None) -> None:
        """One control step, written into ``out`` (the simulation loop's form of :meth:`step`).

        A built-in compiled compensator runs inside the compiled step
        (:func:`~hybrid_impedance.kernels.control.control_step`); a compensator
        written in Python, or one that brings its own kernel, or an acceleration
        estimator written in Python, is called between the outer law and the
        inverse dynamics.

        Args:
            out: the record :data:`~hybrid_impedance.kernels.records.STEP`: τ, then x,
                ẋ, e, ė, ẍ_t, Φ, x_t, f_e, ε, σ_min, λ².
            ref: the reference row [p_ref; v_ref; a_ref; f_d], world
                (:data:`~hybrid_impedance.kernels.records.REFERENCE`, see :meth:`step`).
            R_ref: (3, 3) the reference orientation (used on rotational axes).
            w_e, dx_true: as in :meth:`step`.

        Raises:
            TaskError: the task Jacobian is singular and the damping is off.
            CompensatorError: the compensator failed (its run's fault).
        """
        # where ε's ẍ comes from (see _inputs), inline: this is the hot path of a step
        kernel = self._kernel_fd or (self._oracle and dx_true is None)
        self._C[_ESTIMATE] = 1 if kernel else 0
        if self._needs_prepare:
            self.prepare(state.q, state.R_world_tool, R_ref)
        if self._has_terms:
            self._terms(self._form, state.q, state.dq)  # type: ignore[arg-type]
        if kernel and self._fast:
            live = self._live
            if live and state.M is live[0] and state.h is live[1] and \
                    state.p_world_tool is live[2]:  # the model's live views: in the table
                code = _control_step_live(self._table, state.q, state.J, state.Jdot_dq,
                                          state.dq, ref, w_e, out)
            else:
                code = _control_step_at(self._table, state.q, state.J, state.Jdot_dq, state.M,
                                        state.h, state.p_world_tool, state.dq, ref, w_e, out)
        else:
            code = self._python_step(out, state, ref, w_e, dx_true)
        if code:
            self._raise(code, out)

    def _raise(self, code: int, out: np.ndarray) -> None:
        """The error of a step's fault code (SINGULAR, COMPENSATOR_FAULT)."""
        if code == _codes.SINGULAR:
            raise singular_jacobian_error(float(out[self._out.sigma_min]))
        if code == _codes.COMPENSATOR_FAULT:
            raise CompensatorError(f"{type(self.compensator).__name__} returned a fault code "
                                   "or a non-finite output")

    @staticmethod
    def _terms(form: CompiledForm, q: np.ndarray, dq: np.ndarray) -> None:
        """A compiled form's per-sample terms (Pinocchio); its exception is its fault."""
        try:
            form.terms(q, dq, form.aux)  # type: ignore[misc]
        except Exception as exc:  # a plug-in's code: any failure ends the run, not the process
            raise CompensatorError(f"the compensator's terms failed: {exc}") from exc

    def finish(self, out: np.ndarray, state: KinematicState, ref: np.ndarray,
               R_ref: np.ndarray, w_e: np.ndarray, dx_true: np.ndarray | None = None) -> None:
        """The end of a run at the state after its last interval: ε of that interval.

        The outer law of a step (eq 11–14, and ε, eq 18, 20, 21) written into
        ``out`` as :meth:`step_into` does, without a command: the compensator
        neither learns nor outputs. ``out``'s ε is the last interval's.
        """
        self._inputs(state.q, state.R_world_tool, R_ref, dx_true)
        _kc.outer_law(self._W, self._C, state.J, state.dq, state.p_world_tool, ref, w_e, out)
        self._python_eps(out, dx_true)

    def prepare(self, q: np.ndarray, R_world_tool: np.ndarray, R_ref: np.ndarray) -> None:
        """The step's inputs the kernels do not compute, into the workspace.

        The rotations' logs (Pinocchio's ``log3``) on a task with rotational
        axes, and the posture error q_posture ⊖ q on a redundant arm with a
        posture impedance.

        Args:
            q: (nq,) the configuration; R_world_tool: (3, 3) the tool's rotation
                (the controller's model); R_ref: (3, 3) the reference's.
        """
        if self._has_rot:
            self.task.rotations(R_world_tool, R_ref, self._rot)
        if self.nullspace is not None:
            if self.model.flat:  # difference(q, q_posture) = q_posture − q, written in place
                np.subtract(self.nullspace.q_posture, q, out=self._dq_ns)
            else:
                self._dq_ns[:] = self.model.difference(q, self.nullspace.q_posture)

    def _inputs(self, q: np.ndarray, R_world_tool: np.ndarray, R_ref: np.ndarray,
                dx_true: np.ndarray | None) -> None:
        """:meth:`prepare`, and where ε's acceleration comes from this step.

        The kernel's finite difference, unless a Python estimator, or the oracle
        given a true velocity that is not the measured one, provides it.
        """
        self._C[_ESTIMATE] = 1 if self._kernel_fd or (self._oracle and dx_true is None) else 0
        if self._needs_prepare:
            self.prepare(q, R_world_tool, R_ref)

    def _python_eps(self, out: np.ndarray, dx_true: np.ndarray | None) -> None:
        """ε from a Python estimator (or the oracle's true velocity), after the outer law."""
        C, o = self._C, self._out
        if C[_ESTIMATE] != 0:
            return  # the kernel's own finite difference (outer_law)
        dx = out[o.dx:o.e]
        sample = TaskSample(out[o.x:o.dx].copy(), dx.copy(),
                            dx.copy() if dx_true is None else dx_true)
        if C[_SAMPLE] > 0:
            self._eps[:] = self._xdd_prev - self.acceleration.update(sample)
        else:
            self.acceleration.reset(sample)
        out[o.eps:o.sigma_min] = self._eps

    def _python_step(self, out: np.ndarray, state: KinematicState, ref: np.ndarray,
                     w_e: np.ndarray, dx_true: np.ndarray | None) -> int:
        """The step with the compensator (or the estimator) between the controller's kernels.

        The outer law; ε from a Python estimator; the compensator: its compiled
        kernel (a built-in's by kind, a plug-in's own) or its Python :meth:`step`;
        then Φ and τ_c into eq 15 (:func:`~hybrid_impedance.kernels.control.
        apply_compensation`). ``tau_prev`` of the next sample is this command
        (before any saturation by the limits, which the controller does not see).

        Returns:
            A code of :mod:`hybrid_impedance.kernels.codes` (OK, SINGULAR,
            COMPENSATOR_FAULT).
        """
        o, W, C, n = self._out, self._W, self._C, self.model.n
        k = int(C[_SAMPLE])
        _kc.outer_law(W, C, state.J, state.dq, state.p_world_tool, ref, w_e, out)
        self._python_eps(out, dx_true)
        ci = _kc.compensator_input(W, C, state.Jdot_dq, ref)
        phi, tau_c, form = out[o.phi:o.x_t], self._tau_c, self._form
        phi[:], tau_c[:] = 0.0, 0.0
        if form is not None:
            args = (form.state, form.params, form.aux, k, self.dt, state.q, state.dq, state.M,
                    state.h, state.J, w_e, ci, out, phi, tau_c)
            own = form.kernel  # a plug-in's own kernel, or None: a built-in's, by kind
            try:
                code = int(own(*args) if own is not None
                           else _kcomp.compensator_step(form.kind, *args))
            except Exception as exc:  # a kernel's raise is the run's fault, not the process's
                raise CompensatorError(f"the compensator's kernel raised: {exc}") from exc
            code = int(_kc.compiled_code(code, phi, tau_c))
        else:
            comp = self.compensator
            inp = self.sample_input(out, state, ref, w_e, k)
            if k == 0:
                comp.start(inp)
            res = comp.step(inp)
            if res.phi is not None:
                phi[:] = res.phi
            if res.tau is not None:
                tau_c[:] = res.tau
            code = _codes.OK
        if self.layers is not None:  # where Φ joins ẍ_t, before eq 15
            self._apply_layers(out, state, ref, tau_c)
        code = int(_kc.apply_compensation(W, C, state.M, state.h, state.J, state.Jdot_dq,
                                          state.dq, w_e, code, tau_c, out))
        if form is None:
            # the inner loop's joint acceleration, τ = M̂ q̈_cmd + ĥ + Jᵀ w_e (eq 15 in joints)
            self._ddq_cmd[:] = np.linalg.solve(state.M, out[:n] - state.h - state.J.T @ w_e)
        return code

    def _apply_layers(self, out: np.ndarray, state: KinematicState, ref: np.ndarray,
                      tau_c: np.ndarray) -> None:
        """The passivity layers on the step's record: ẍ_t's force rows, Φ and τ_c (in place).

        Called where Φ joins ẍ_t, before the inverse dynamics (eq 15), so ε (eq 18)
        compares the measured acceleration with the ẍ_t that was commanded.
        """
        o = self._out
        self.layers.apply(out[o.xdd_t:o.phi], out[o.phi:o.x_t], tau_c,  # type: ignore[union-attr]
                          out[o.dx:o.e], out[o.de:o.xdd_t], out[o.e:o.de], out[o.f_e:o.eps],
                          ref[15:], state.dq)

    def sample_input(self, out: np.ndarray, state: KinematicState, ref: np.ndarray,
                     w_e: np.ndarray, k: int) -> CompensatorInput:
        """What a Python compensator reads at sample k, from a step's record so far.

        Args:
            out: the step's record after the outer law (x, ẋ, e, ė, ẍ_t, x_t, f_e, ε filled).
            state, ref, w_e: the step's inputs (see :meth:`step_into`).
            k: the run's sample index (an interval has ended, and ε exists, from k = 1).
        """
        o, task, g = self._out, self.task, self.gains
        J_task = task.project(state.J)
        return CompensatorInput(
            t=k * self.dt, dt=self.dt, q=state.q.copy(), dq=state.dq.copy(),
            tau_prev=self._input["tau_prev"].copy(), w_e=np.array(w_e, dtype=float),
            M=state.M.copy(), h=state.h.copy(), J=state.J.copy(), J_task=J_task,
            Jdot_dq_task=task.project(state.Jdot_dq),
            eps=self._eps.copy() if k > 0 else None, x=out[o.x:o.dx].copy(),
            dx=out[o.dx:o.e].copy(), e=out[o.e:o.de].copy(), de=out[o.de:o.xdd_t].copy(),
            f_e=out[o.f_e:o.eps].copy(), f_d=np.asarray(self._input["f_d"], dtype=float).copy(),
            xdd_t=out[o.xdd_t:o.phi].copy(), force_mask=task.force_mask, Bd=g.Bd, Kd=g.Kd,
            Md=g.Md, ddq_cmd_prev=self._ddq_cmd.copy() if k else None, model=self.model,
            x_t=out[o.x_t:o.f_e].copy())
