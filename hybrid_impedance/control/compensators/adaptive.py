"""Adaptive inverse dynamics on the estimate's inertial parameters (Craig, Hsu & Sastry 1987).

Source: J. J. Craig, P. Hsu, S. S. Sastry, "Adaptive control of mechanical
manipulators", IJRR 6(2), 1987. Chosen over Slotine & Li (IJRR 6(3), 1987)
because it adapts the parameters of an inverse-dynamics (computed-torque) inner
loop, which is what eq 15 and this project's controller are; Slotine–Li
replaces the law itself (a sliding reference q̇_r in C(q, q̇) q̇_r).

Parameters π (10 per body, Pinocchio's ``toDynamicParameters()``: m, m c,
rotational inertia about the joint frame), regressor Y(q, q̇, q̈) (n, 10 nb) from
``pin.computeJointTorqueRegressor``: M(q) q̈ + C q̇ + g = Y π. With the estimate's
π̂_0 in the inner loop (M̂ q̈_cmd + ĥ = Y(q, q̇, q̈_cmd) π̂_0) the output

    τ_c = Y(q, q̇, q̈_cmd) (π̂ − π̂_0)                                   (n,), N·m

makes the command Y(q, q̇, q̈_cmd) π̂ + Jᵀ w_e, Craig's adaptive computed torque,
and on the plant Y(q, q̇, q̈) π = τ − Jᵀ w_e Craig's error equation holds:

    M(π̂) E = Y(q, q̇, q̈) π̃,   E = q̈_cmd − q̈,  π̃ = π − π̂

(in a computed-torque loop E = ë + K_v ė + K_p e, Craig's E). Craig's law
π̂̇ = Γ Yᵀ M(π̂)⁻¹ E gives V̇ = −2 ‖E‖² for V = π̃ᵀ Γ⁻¹ π̃; Craig et al. need
M(π̂) invertible and project π̂ onto a known set.

The set here: every body physically consistent, its pseudo-inertia
J = [[½ tr(I) 1 − I, m c], [(m c)ᵀ, m]] (4 × 4, kg·m², kg·m, kg) positive
definite. A constant Γ on the raw parameters (diag of each parameter's scale²)
with eigenvalue clipping of J diverged in our trials on the 2-DOF arm; without
clipping the gradient left the set at once (min eigenvalue −0.29). Our reading:
only some combinations are identifiable (I_yy but not I_zz about a y-axis joint);
lowering I_yy alone drives J's ½(I_xx + I_yy − I_zz) negative, and clipping
raises I_yy back. So Γ is the natural gradient of the pseudo-inertias'
affine-invariant metric (Lee, Kwon & Park, "A natural adaptive control law for
robot manipulators", IROS 2018; Wensing & Slotine, PLoS ONE 2020: the log-det
Bregman divergence as Lyapunov function), applied with the exponential map:

    G_b = ∂(gᵀπ)/∂J_b (4 × 4), g = Yᵀ M(π̂)⁻¹ E,
    J_b ← J_b^½ expm(c J_b^½ G_b J_b^½) J_b^½,   c = γ Δ / (1 + γ Δ tr(H Γ_J Hᵀ)),

H = M(π̂)⁻¹ Y, Γ_J the linear map g ↦ Δπ of J G J (per body, PD): positive
definite at every sample by construction; to first order π̂ += c Γ_J g, Craig's
law with Γ = γ Γ_J(π̂), normalised (Ioannou & Sun 1996 §4.3) so that the discrete
step is, to first order, a contraction of H π̃ whatever γ. As a safeguard J's eigenvalues are
then clipped at ε_b = 10⁻³ λ_min(J_b(π̂_0)) (``pin.PseudoInertia.FromMatrix``).

Per sample, Craig's E in its torque form (equal to q̈_cmd − q̈ under the law,
and free of the O(Δ) mismatch between a held q̈_cmd and the interval's mean q̈):
E = M(π̂)⁻¹ (τ_{k−1} − Jᵀ w̄_e − Y π̂), with Y and M(π̂) at the interval's
midpoint state and mean acceleration a_k = (q̇_k − q̇_{k−1})/Δ, τ_{k−1} the whole
torque applied (``tau_prev``). τ_c uses this sample's q̈_cmd: the task part of
the inner loop, M̂⁻¹ J_tᵀ Λ̂ (ẍ_t − J̇_t q̇), Λ̂ = (J_t M̂⁻¹ J_tᵀ)⁻¹ (N̂ᵀ τ_0 is not
in the interface).

Friction (``friction=True``): 2 parameters per joint more, θ_f = (b, f_c) ≥ 0,
with the project's model τ_f = b ⊙ q̇ + f_c ⊙ tanh(q̇/v_s) (v_s = 0.01 rad/s) as
columns Y_f = [diag(q̇), diag(tanh(q̇/v_s))] appended to Y (the estimate has none:
θ_f starts at 0); their step is Craig's Euclidean one, Γ_f = γ_f I, inside the
same normalisation, then clipped at 0. γ_f = 100 (ours: on the 2-DOF test after
10 s, γ_f = 1 left b_1 and f_c1 below 10 % of their true values, and 10⁴ left the
inertial error 16× down against 25× with 100).

Gain rule (ours; the source leaves Γ to the designer): the metric makes the
step relative to each body's own inertia, the normalisation bounds it, and γ
(1/s per unit of tr(H Γ_J Hᵀ)) sets the fraction γΔ tr/(1 + γΔ tr) of the current
error one step removes. Default γ = 0.05; on the 2-DOF test trajectory tr(H Γ_J Hᵀ)
is large enough that γ from 0.005 to 10⁴ gave about the same convergence (28–32×
in 10 s in the row space of the regressor).

Compiled form (:meth:`AdaptiveInverseDynamics.compiled`):
:func:`hybrid_impedance.kernels.adaptive.adaptive_step` inside the fused control
step, with M(π̂) and τ_c by Newton–Euler on the parameters
(:mod:`hybrid_impedance.kernels.rnea`) and one Pinocchio call per sample (the
midpoint regressor, the form's ``terms``); on an estimate that is not a chain of
1-DOF joints it runs from Python.
:meth:`AdaptiveInverseDynamics.step` is its reference (``HIC_COMPENSATOR_PATH=python``),
and :class:`AdaptiveKernels` drives the same kernel from a
:class:`~.base.CompensatorInput` (tests, benchmarks/compensator_kernels.py).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pinocchio as pin

from ...errors import ParameterError
from ...kernels import adaptive as _ka
from ...kernels.compensators import KIND_ADAPTIVE
from ...robot.chain import Chain
from .base import (
    Compensator,
    CompensatorInput,
    CompensatorOutput,
    CompileContext,
    CompiledForm,
)

__all__ = ["AdaptiveInverseDynamics", "AdaptiveKernels", "body_parameters", "CLIP_FRACTION",
           "midpoint_regressor", "pseudo_inertias"]


CLIP_FRACTION = 1e-3


def _basis() -> np.ndarray:
    """T (10, 16): π = T vec(J) for a symmetric pseudo-inertia J (linear)."""
    T = np.empty((10, 16))
    for k in range(16):
        E = np.zeros((4, 4))
        E.flat[k] = 1.0
        T[:, k] = pin.PseudoInertia.FromMatrix(0.5 * (E + E.T)).toDynamicParameters()
    return T


_T = _basis()
#: T's non-zero entries (19 of 160), as the kernels take it: π[p] += v J.flat[e].
_T_PARAM, _T_ENTRY = (a.astype(np.int64) for a in np.nonzero(_T))
_T_VALUE = _T[_T_PARAM, _T_ENTRY].copy()
if _T_VALUE.size != _ka.T_NONZEROS:  # pragma: no cover - a Pinocchio whose parameters moved
    raise ImportError(f"pinocchio's pseudo-inertia map has {_T_VALUE.size} non-zero entries, "
                      f"the adaptive kernels {_ka.T_NONZEROS}")


def body_parameters(model: pin.Model) -> np.ndarray:
    """(10 nb,) the dynamic parameters of every body, in joint order."""
    return np.concatenate([model.inertias[i].toDynamicParameters()
                           for i in range(1, model.njoints)])


def pseudo_inertias(pi: np.ndarray) -> list[np.ndarray]:
    """The 4 × 4 pseudo-inertia of each body's 10 parameters."""
    return [pin.PseudoInertia.FromDynamicParameters(pi[10 * b:10 * b + 10]).toMatrix()
            for b in range(len(pi) // 10)]


def _sym_fn(J: np.ndarray, f) -> np.ndarray:
    w, U = np.linalg.eigh(0.5 * (J + J.T))
    return (U * f(w)) @ U.T


class AdaptiveInverseDynamics(Compensator):
    """Craig–Hsu–Sastry adaptation in the pseudo-inertia metric; τ_c = Y(q, q̇, q̈_cmd)(π̂ − π̂_0).

    Args:
        gamma: γ, 1/s (see the gain rule).
    """

    name: ClassVar[str] = "adaptive"

    def __init__(self, gamma: float = 0.05, friction: bool = False,
                 smoothing_velocity: float = 0.01, gamma_f: float = 100.0):
        if not gamma > 0 or not smoothing_velocity > 0:
            raise ParameterError("gamma", "gamma and smoothing_velocity must be positive")
        self.gamma = float(gamma)
        self.friction = bool(friction)
        self.v_s = float(smoothing_velocity)
        self.theta_f = np.zeros(0)
        self.gamma_f = float(gamma_f)
        self.pi = np.zeros(0)
        self._t = -np.inf

    def compiled(self, ctx: CompileContext) -> CompiledForm | None:
        """:func:`~hybrid_impedance.kernels.adaptive.adaptive_step` on a fresh state (π̂ = π̂_0).

        Its ``terms`` make the sample's one Pinocchio call, the regressor at the last
        interval's midpoint (from the state's q_{k−1}, q̇_{k−1}). None (the Python
        path) unless the estimate is a chain of 1-DOF joints (:meth:`Chain.of`).
        """
        model = ctx.model.model
        chain = Chain.of(model)
        if chain is None:
            return None
        n = ctx.n
        state, params = np.zeros(_ka.STATE.size(n)), np.zeros(_ka.PARAMS.size(n))
        aux = np.zeros(_ka.AUX.size(n))
        s, p = _ka.STATE.views(state, n), _ka.PARAMS.views(params, n)
        pi0 = body_parameters(model)
        J0 = np.array(pseudo_inertias(pi0))
        s["pi"][:], s["J"][:] = pi0, J0.ravel()
        p["pi0"][:], p["floor"][:] = pi0, CLIP_FRACTION * np.linalg.eigvalsh(J0)[:, 0]
        for name in ("R0", "p0", "s_v", "s_w", "parents", "gravity"):
            p[name][:] = np.ravel(getattr(chain, name))
        p["t_param"][:], p["t_entry"][:], p["t_value"][:] = _T_PARAM, _T_ENTRY, _T_VALUE
        p["gamma"][:], p["gamma_f"][:], p["v_s"][:] = self.gamma, self.gamma_f, self.v_s
        p["friction"][:] = self.friction
        # the run's π̂, θ_f and pseudo-inertias are this object's too (views), as after a
        # Python run
        self.pi0, self.nb, self.floor, self.pi = pi0, n, p["floor"], s["pi"]
        self.theta_f = s["theta_f"] if self.friction else s["theta_f"][:0]
        self.J = list(s["J"].reshape(n, 4, 4))
        return CompiledForm(KIND_ADAPTIVE, state, params, aux,
                            midpoint_regressor(model, s["q_prev"], s["dq_prev"], ctx.dt,
                                               aux.reshape(n, 10 * n)))

    def start(self, inp: CompensatorInput) -> None:
        """π̂ = π̂_0, the estimate's bodies."""
        model = inp.model.model
        self.pi0 = body_parameters(model)
        self.nb = len(self.pi0) // 10
        self.floor = CLIP_FRACTION * np.array(
            [np.linalg.eigvalsh(J)[0] for J in pseudo_inertias(self.pi0)])
        self.pi = self.pi0.copy()
        self.theta_f = np.zeros(2 * model.nv if self.friction else 0)
        self.J = pseudo_inertias(self.pi)
        self._eig: list[tuple[np.ndarray, np.ndarray]] = []
        for J in self.J:
            w, U = np.linalg.eigh(J)
            self._eig.append((w, U))
        self._model = model.copy()  # carries π̂, for M(π̂)
        self._data = self._model.createData()
        self._prev = (np.asarray(inp.q, float).copy(), np.asarray(inp.dq, float).copy(),
                      inp.J.T @ inp.w_e)
        self._t = inp.t

    def regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """(n, 10 nb) Y(q, q̇, q̈)."""
        return pin.computeJointTorqueRegressor(self._model, self._data, q, dq, ddq).copy()

    def friction_regressor(self, dq: np.ndarray) -> np.ndarray:
        """(n, 2n) Y_f = [diag(q̇), diag(tanh(q̇/v_s))] (empty without friction)."""
        if not self.friction:
            return np.zeros((len(dq), 0))
        return np.hstack([np.diag(dq), np.diag(np.tanh(dq / self.v_s))])

    def adapt(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, tau: np.ndarray,
              dt: float) -> None:
        """One normalised natural-gradient step of Craig's law.

        (q, q̇, q̈) the interval's mean state and acceleration, τ (n,) the joint
        torque the plant received over it; E = M(π̂)⁻¹ (τ − Y π̂).
        """
        Y = self.regressor(q, dq, ddq)
        M = pin.crba(self._model, self._data, q)
        M = np.triu(M) + np.triu(M, 1).T
        Yf = self.friction_regressor(dq)
        H = np.linalg.solve(M, Y)
        Hf = np.linalg.solve(M, Yf)
        E = np.linalg.solve(M, tau - Y @ self.pi - Yf @ self.theta_f)
        g = H.T @ E
        n = len(E)
        gains, Gs = 0.0, []
        for b, J in enumerate(self.J):
            sl = slice(10 * b, 10 * b + 10)
            # tr(H_b Γ_b H_bᵀ) = Σ_r tr((J X_r)²), X_r = ∂(h_r·π)/∂J for each row h_r of H_b
            JX = J @ (H[:, sl] @ _T).reshape(n, 4, 4)
            gains += float(np.einsum("rij,rji->", JX, JX))
            Gs.append((g[sl] @ _T).reshape(4, 4))
        gains += self.gamma_f * float(np.sum(Hf**2))
        c = self.gamma * dt / (1.0 + self.gamma * dt * gains)
        self.theta_f = np.maximum(self.theta_f + c * self.gamma_f * (Hf.T @ E), 0.0)
        for b, G in enumerate(Gs):
            w, U = self._eig[b]
            R = (U * np.sqrt(w)) @ U.T
            Jn = R @ _sym_fn(c * R @ (0.5 * (G + G.T)) @ R, np.exp) @ R
            w, U = np.linalg.eigh(0.5 * (Jn + Jn.T))
            w = np.maximum(w, self.floor[b])
            self._eig[b] = (w, U)
            Jn = (U * w) @ U.T
            self.J[b] = Jn
            p = pin.PseudoInertia.FromMatrix(Jn).toDynamicParameters()
            self.pi[10 * b:10 * b + 10] = p
            self._model.inertias[b + 1] = pin.Inertia.FromDynamicParameters(p)

    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """Adapt on the last interval, then τ_c for this sample."""
        if not self.pi.size:
            self.start(inp)
        q, dq = np.asarray(inp.q, float), np.asarray(inp.dq, float)
        jw = inp.J.T @ inp.w_e
        if inp.t - self._t >= 0.5 * inp.dt:
            q0, dq0, jw0 = self._prev
            a = (dq - dq0) / inp.dt
            # the plant received τ − Jᵀ w_e; the interval's mean state by the midpoint
            self.adapt(0.5 * (q0 + q), 0.5 * (dq0 + dq), a,
                       inp.tau_prev - 0.5 * (jw + jw0), inp.dt)
        self._t = inp.t
        self._prev = (q.copy(), dq.copy(), jw)
        Jt, M = inp.J_task, inp.M
        MiJt = np.linalg.solve(M, Jt.T)
        ddq_cmd = MiJt @ np.linalg.solve(Jt @ MiJt, inp.xdd_t - inp.Jdot_dq_task)
        tau = self.regressor(q, dq, ddq_cmd) @ (self.pi - self.pi0)
        return CompensatorOutput(tau=tau + self.friction_regressor(dq) @ self.theta_f)


def midpoint_regressor(model: pin.Model, q_prev: np.ndarray, dq_prev: np.ndarray, dt: float,
                       Y: np.ndarray):
    """The compiled form's ``terms``: Y (n, 10n) ← Y(q_mid, q̇_mid, (q̇ − q̇_{k−1})/Δ).

    The midpoint of the interval that ends at this sample, from the state's views
    q_prev, dq_prev (the kernel's last sample), exactly as
    :func:`hybrid_impedance.kernels.adaptive.interval` computes it; on a ``pin.Data``
    of its own. At k = 0 (q_prev = 0) the kernel does not read it.
    """
    data = model.createData()
    regressor = pin.computeJointTorqueRegressor

    def terms(q: np.ndarray, dq: np.ndarray, aux: np.ndarray) -> None:
        Y[:] = regressor(model, data, 0.5 * (q_prev + q), 0.5 * (dq_prev + dq),
                         (dq - dq_prev) / dt)
    return terms


class AdaptiveKernels:
    """The per-sample work of :class:`AdaptiveInverseDynamics` on its kernels.

    The same law as :meth:`AdaptiveInverseDynamics.step` (module docstring): one
    Pinocchio call per sample (``computeJointTorqueRegressor`` at the last
    interval's midpoint) and one kernel (:func:`hybrid_impedance.kernels.adaptive.sample`),
    which computes M(π̂) and τ_c = Y(q, q̇, q̈_cmd)(π̂ − π̂_0) by Newton–Euler on the
    parameters (:mod:`hybrid_impedance.kernels.rnea`) instead of setting every
    body's inertia in a Pinocchio model and calling ``crba`` and the regressor again.

    Args:
        comp: the compensator whose gains it takes.
        model: the controller's estimate (π̂_0 is its bodies), a chain of 1-DOF
            joints (:meth:`Chain.of`).

    Attributes:
        pi0, pi: (10 nb,) π̂_0 and π̂; J: (nb, 4, 4) the bodies' pseudo-inertias;
        theta_f: (2n,) or (0,) the friction parameters; floor: (nb,) the clip floors ε_b.
    """

    def __init__(self, comp: AdaptiveInverseDynamics, model: pin.Model):
        chain = Chain.of(model)
        if chain is None:
            raise ParameterError("robot", "the adaptive law's kernels need a chain of "
                                 "revolute or prismatic joints")
        self.chain = chain
        self.gamma, self.gamma_f, self.v_s = comp.gamma, comp.gamma_f, comp.v_s
        n = model.nv
        self.pi0 = body_parameters(model)
        self.nb = len(self.pi0) // 10
        self.J = np.array(pseudo_inertias(self.pi0))
        self.floor = CLIP_FRACTION * np.linalg.eigvalsh(self.J)[:, 0]
        self.pi = self.pi0.copy()
        self.theta_f = np.zeros(2 * n if comp.friction else 0)
        self._model = model.copy()
        self._data = self._model.createData()
        self.q_prev, self.dq_prev, self.jw_prev = np.zeros(n), np.zeros(n), np.zeros(n)
        self._Y = np.zeros((n, 10 * self.nb))

    def sample(self, k: int, dt: float, q: np.ndarray, dq: np.ndarray, tau_prev: np.ndarray,
               J: np.ndarray, w_e: np.ndarray, M: np.ndarray, J_task: np.ndarray,
               Jdot_dq_task: np.ndarray, xdd_t: np.ndarray, tau: np.ndarray) -> bool:
        """Sample k: adapt on the last interval (k > 0), then τ_c into tau (n,), N·m.

        Args:
            k: the run's sample index (0: start, no interval yet); dt: Δ, s.
            q, dq, tau_prev, J, w_e, M, J_task, Jdot_dq_task, xdd_t: as in
                :class:`~.base.CompensatorInput`.

        Returns:
            False when M(π̂), M̂ or J_t M̂⁻¹ J_tᵀ is not positive definite.
        """
        if k > 0:  # the midpoint exactly as kernels.adaptive.interval computes it
            self._Y = pin.computeJointTorqueRegressor(
                self._model, self._data, 0.5 * (self.q_prev + q), 0.5 * (self.dq_prev + dq),
                (dq - self.dq_prev) / dt)
        c = self.chain
        return _ka.sample(k, dt, q, dq, tau_prev, J, w_e, M, J_task, Jdot_dq_task, xdd_t,
                          self._Y, c.R0, c.p0, c.s_v, c.s_w, c.parents, c.gravity, self.gamma,
                          self.gamma_f, self.v_s, _T_PARAM, _T_ENTRY, _T_VALUE, self.floor,
                          self.pi0, self.pi, self.J, self.theta_f, self.q_prev, self.dq_prev,
                          self.jw_prev, tau) == 0
