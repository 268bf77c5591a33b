"""Linear stability of the sampled hybrid impedance loop in steady contact (docs/stability.md).

One force-controlled axis (eq 10–11) closed through the wall, and one
impedance-controlled axis (eq 12–13), each linearised about steady contact:

- the arm along the axis is a mass ``m`` (the plant's task-space inertia,
  1 / (J_t M⁻¹ J_tᵀ)_ii), driven by the force ``u`` the inner loop (eq 15)
  commands: m ẍ = u − f_e(t);
- the inner loop's model error is a gain error: u = κ m ẍ_t + f_e,k, with
  κ = (Λ⁻¹ Λ̂)_ii (1 for an exact model; ≈ the model's scale for a uniformly
  scaled one) and f_e,k the force measured at the sample;
- the controller samples x, ẋ, f_e every ``dt`` and holds u in between (zero-order hold);
- the wall: the Mills–Lockhorst model (eq 8–9) or a spring-damper.

Between samples the plant is linear, ż = A z + B u, and the controller is
u_k = −K z_k + const, so the sampled closed loop is z_{k+1} = (Φ − Γ K) z_k,
Φ = e^{A dt}, Γ = ∫₀^dt e^{A s} ds B. With A = V diag(λ) V⁻¹ and the loop
transfer K (sI − A)⁻¹ B = Σ r_i / (s − λ_i), the characteristic polynomial is
(eq ST1 of docs/stability.md)

    P(z) = Π_j (z − p_j) + Σ_i c_i Π_{j≠i} (z − p_j),
    p_i = e^{λ_i dt},  c_i = r_i (p_i − 1) / λ_i,

and the loop is stable iff every root lies inside the unit circle. The margin
returned is 1 − max |root| (> 0 stable). Nothing here assumes a robot: the
arm enters through m and κ only; :func:`axis_parameters` computes them from
two models at one posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import ParameterError


@dataclass(frozen=True)
class MillsLockhorstContact:
    """The wall of eq 8–9 for the analysis: K_e1 ∥ (K_e2 in series with B_e).

    Attributes:
        Ke1, Ke2: N/m (> 0). Be: N·s/m (> 0).
    """

    Ke1: float
    Ke2: float
    Be: float


@dataclass(frozen=True)
class SpringDamperContact:
    """A Kelvin–Voigt wall f = K x + B ẋ.

    Attributes:
        K: N/m (> 0). B: N·s/m (≥ 0).
    """

    K: float
    B: float = 0.0


Contact = MillsLockhorstContact | SpringDamperContact


@dataclass(frozen=True)
class ForceAxis:
    """A force-controlled axis in steady contact (eq 10–11 with eq 15's gain error).

    Attributes:
        Md: desired inertia, kg. Bd: desired damping, N·s/m (any sign: the
            analysis also covers the unstable side).
        kappa: inner-loop gain error (Λ⁻¹ Λ̂)_ii, dimensionless.
        mass: the plant's inertia along the axis, kg.
        dt: control period, s.
        wall: the contact model.
        damping: the plant's own viscous damping along the axis (joint friction
            seen at the tool, unknown to the controller), N·s/m: m ẍ = u − f_e − b ẋ.
    """

    Md: float
    Bd: float
    kappa: float
    mass: float
    dt: float
    wall: Contact
    damping: float = 0.0


@dataclass(frozen=True)
class ImpedanceAxis:
    """An impedance-controlled axis (eq 12–13) with the gain error κ.

    Attributes:
        Md, Bd, Kd: desired inertia (kg), damping (N·s/m), stiffness (N/m).
        kappa: inner-loop gain error, dimensionless.
        dt: control period, s.
    """

    Md: float
    Bd: float
    Kd: float
    kappa: float
    dt: float


@dataclass(frozen=True)
class SampledLoop:
    """The continuous plant between samples and the sampled feedback u_k = −K z_k.

    Attributes:
        A: (n, n) plant matrix (z = [x, ẋ] or [x, ẋ, x_i] for the Mills–Lockhorst wall).
        B: (n, 1) input matrix (u in N).
        K: (1, n) feedback gain.
        dt: s.
    """

    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    dt: float


@dataclass(frozen=True)
class StabilityMargin:
    """Predicted stability of the linearised sampled loop.

    Attributes:
        margin: 1 − max |root| over both axes (> 0: stable).
        force_margin, impedance_margin: the same per axis (impedance None if absent).
        force_roots, impedance_roots: the roots of P(z).
    """

    margin: float
    force_margin: float
    impedance_margin: float | None
    force_roots: np.ndarray
    impedance_roots: np.ndarray | None

    @property
    def stable(self) -> bool:
        """Every root inside the unit circle (margin > 0)."""
        return self.margin > 0


def _check(name: str, value: float, positive: bool = True) -> float:
    v = float(value)
    if not np.isfinite(v) or (positive and not v > 0):
        raise ParameterError(name, f"must be {'positive' if positive else 'finite'}, got {value!r}")
    return v


def force_loop(axis: ForceAxis) -> SampledLoop:
    """(A, B, K) of a force axis in steady contact.

    m ẍ = u − f_e − b ẋ,  u_k = κ m ẍ_t,k + f_e,k,
    ẍ_t,k = (f_d − f_e,k − B_d ẋ_k) / M_d (eq 11, 15), f_e = C_f z (eq 8–9 or K x + B ẋ).

    Raises:
        ParameterError: a non-positive mass, inertia, period or wall parameter.
    """
    m, Md = _check("mass", axis.mass), _check("Md", axis.Md)
    dt = _check("dt", axis.dt)
    Bd, kappa = _check("Bd", axis.Bd, False), _check("kappa", axis.kappa, False)
    b = _check("damping", axis.damping, False)
    w = axis.wall
    if isinstance(w, MillsLockhorstContact):
        K1, K2, Be = _check("Ke1", w.Ke1), _check("Ke2", w.Ke2), _check("Be", w.Be)
        a = K2 / Be
        A = np.array([[0.0, 1.0, 0.0],
                      [-(K1 + K2) / m, 0.0, K2 / m],      # eq 8 in m ẍ = u − f_e
                      [a, 0.0, -a]])                       # eq 9
        C_f = np.array([K1 + K2, 0.0, -K2])
    elif isinstance(w, SpringDamperContact):
        K, Bw = _check("K", w.K), _check("B", w.B, False)
        A = np.array([[0.0, 1.0], [-K / m, -Bw / m]])
        C_f = np.array([K, Bw])
    else:
        raise ParameterError("wall", f"unknown contact model {w!r}")
    A[1, 1] -= b / m
    B = np.zeros((len(A), 1))
    B[1, 0] = 1.0 / m
    rho = kappa * m / Md
    e_v = np.zeros(len(A))
    e_v[1] = 1.0
    # u_k = (1 − ρ) f_e,k − ρ B_d ẋ_k + ρ f_d, the constant f_d dropped
    K_fb = -((1.0 - rho) * C_f - rho * Bd * e_v)
    return SampledLoop(A, B, K_fb[None, :], dt)


def impedance_loop(axis: ImpedanceAxis) -> SampledLoop:
    """(A, B, K) of an impedance axis in error coordinates z = [e, ė].

    ë = −κ (B_d ė_k + K_d e_k) / M_d between samples (eq 13, 15), u = ë.
    """
    Md, dt = _check("Md", axis.Md), _check("dt", axis.dt)
    g = _check("kappa", axis.kappa, False) / Md
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    K = g * np.array([[_check("Kd", axis.Kd, False), _check("Bd", axis.Bd, False)]])
    return SampledLoop(A, B, K, dt)


def characteristic_polynomial(loop: SampledLoop) -> np.ndarray:
    """Coefficients (highest power first) of P(z) = det(zI − Φ + Γ K), eq ST1.

    Uses the modal closed form of the module docstring (open-loop poles
    p_i = e^{λ_i dt}, loop residues r_i). When A's eigenvectors are
    ill-conditioned (repeated poles, e.g. the impedance axis's double
    integrator) the limit is taken by the matrix form det(zI − Φ + ΓK).
    """
    A, B, K, dt = loop.A, loop.B, loop.K, loop.dt
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8 and np.all(np.abs(lam) * dt > 1e-9):
        W = np.linalg.inv(V)
        r = (K @ V).ravel() * (W @ B).ravel()          # residues of K (sI − A)⁻¹ B
        p = np.exp(lam * dt)
        c = r * np.expm1(lam * dt) / lam
        P = np.poly(p).astype(complex)
        for i in range(len(p)):
            P[1:] += c[i] * np.poly(np.delete(p, i))
        return np.real_if_close(P, tol=1e6).real
    Phi, Gamma = _zoh(A, B, dt)
    return np.real(np.poly(Phi - Gamma @ K))


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of the zero-order hold, from one exponential of [[A, B], [0, 0]] dt."""
    n, k = B.shape
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def continuous_polynomial(loop: SampledLoop) -> np.ndarray:
    """det(sI − A + B K): the loop with a continuous controller (dt → 0), highest power first."""
    return np.real(np.poly(loop.A - loop.B @ loop.K))


def routh_hurwitz_stable(coeffs: np.ndarray) -> bool:
    """Routh–Hurwitz: all roots of the real polynomial in the open left half-plane.

    Builds the Routh array; stable iff its first column has no sign change and
    no zero (a zero means roots on or across the axis).
    """
    a = np.trim_zeros(np.asarray(coeffs, float), "f")
    if a[0] < 0:
        a = -a
    n = len(a) - 1
    if n == 0:
        return True
    rows = [a[0::2].copy(), a[1::2].copy()]
    width = len(rows[0])
    rows = [np.pad(r, (0, width - len(r))) for r in rows]
    for _ in range(n - 1):
        r1, r2 = rows[-2], rows[-1]
        if r2[0] == 0:
            return False
        new = np.zeros(width)
        new[:-1] = (r2[0] * r1[1:] - r1[0] * r2[1:]) / r2[0]
        rows.append(new)
    first = np.array([r[0] for r in rows[: n + 1]])
    return bool(np.all(first > 0))


def ml_continuous_polynomial(axis: ForceAxis) -> np.ndarray:
    """The closed form of :func:`continuous_polynomial` for the Mills–Lockhorst wall (eq ST3).

    (M_d / κ) s³ + (M_d a / κ + B_d) s² + (B_d a + K_e1 + K_e2) s + K_e1 a,  a = K_e2 / B_e,

    normalised to a monic polynomial. Independent of the plant mass: with a
    continuous force feed-forward (eq 15) the mass cancels.
    """
    w = axis.wall
    if not isinstance(w, MillsLockhorstContact):
        raise ParameterError("wall", "the closed form is for the Mills-Lockhorst wall")
    a = w.Ke2 / w.Be
    c = np.array([axis.Md / axis.kappa, axis.Md * a / axis.kappa + axis.Bd,
                  axis.Bd * a + w.Ke1 + w.Ke2, w.Ke1 * a])
    return c / c[0]


@dataclass(frozen=True)
class SpringWallBounds:
    """Jury's conditions for a force axis on a pure spring wall (B = 0), eq ST4.

    With ω = √(K/m), c = cos ω dt, ρ = κ m / M_d and β = κ B_d sin(ω dt) / (M_d ω):

        P(z) = z² − 2cz + 1 − (1 − ρ)(1 − c)(z + 1) + β (z − 1),

    stable iff ρ (1 − c) > 0 and  (ρ − 1)(1 − c) < β < min(1 + c, 2 + (ρ − 1)(1 − c)).

    Attributes:
        beta: β of the axis.
        beta_low, beta_high: the bounds.
        Bd_low, Bd_high: the same bounds on B_d, N·s/m.
    """

    beta: float
    beta_low: float
    beta_high: float
    Bd_low: float
    Bd_high: float

    @property
    def stable(self) -> bool:
        """β inside its stability interval (eq ST4)."""
        return self.beta_low < self.beta < self.beta_high


def spring_wall_bounds(axis: ForceAxis) -> SpringWallBounds:
    """The closed-form stability interval of B_d on an undamped spring wall (eq ST4)."""
    w = axis.wall
    if not isinstance(w, SpringDamperContact) or w.B != 0:
        raise ParameterError("wall", "the closed form is for a spring wall without damping")
    om = np.sqrt(w.K / axis.mass)
    c, s = np.cos(om * axis.dt), np.sin(om * axis.dt)
    rho = axis.kappa * axis.mass / axis.Md
    per_Bd = axis.kappa * s / (axis.Md * om)
    lo = (rho - 1.0) * (1.0 - c)
    hi = min(1.0 + c, 2.0 + (rho - 1.0) * (1.0 - c))
    return SpringWallBounds(axis.Bd * per_Bd, lo, hi, lo / per_Bd, hi / per_Bd)


def _margin(loop: SampledLoop) -> tuple[float, np.ndarray]:
    roots = np.roots(characteristic_polynomial(loop))
    return 1.0 - float(np.max(np.abs(roots))), roots


def stability_margin(force: ForceAxis, impedance: ImpedanceAxis | None = None
                     ) -> StabilityMargin:
    """The predicted margin 1 − max |root| of the force axis and (optionally) an impedance axis.

    Raises:
        ParameterError: non-positive masses, inertias, stiffnesses or period.
    """
    fm, fr = _margin(force_loop(force))
    im, ir = (None, None) if impedance is None else _margin(impedance_loop(impedance))
    return StabilityMargin(fm if im is None else min(fm, im), fm, im, fr, ir)


@dataclass(frozen=True)
class AxisParameters:
    """What the linear analysis needs from the arm at one posture, per task axis (m,).

    Attributes:
        mass: 1 / (J_t M⁻¹ J_tᵀ)_ii, the plant's inertia seen along axis i, kg (kg·m²).
        kappa: (Λ⁻¹ Λ̂)_ii with Λ⁻¹ = J_t M⁻¹ J_tᵀ and Λ̂⁻¹ = J_t M̂⁻¹ J_tᵀ.
        damping: mass_i · (J_t M⁻¹ D J̄)_ii, the joint damping D seen along axis i
            when the arm moves along the task (q̇ = J̄ ẋ, J̄ = M⁻¹ J_tᵀ Λ), N·s/m.
    """

    mass: np.ndarray
    kappa: np.ndarray
    damping: np.ndarray


def axis_parameters(J_task: np.ndarray, M: np.ndarray, M_hat: np.ndarray,
                    D: np.ndarray | None = None) -> AxisParameters:
    """Effective mass, gain error and damping per task axis.

    Args:
        J_task: (m, n) task Jacobian at the posture.
        M: (n, n) the plant's joint-space inertia. M_hat: (n, n) the controller's.
        D: (n,) or (n, n) the plant's viscous joint damping, N·m·s/rad (None: 0).
    """
    MinvJt = np.linalg.solve(M, J_task.T)
    mob = J_task @ MinvJt
    mob_hat = J_task @ np.linalg.solve(M_hat, J_task.T)
    G = mob @ np.linalg.inv(mob_hat)
    mass = 1.0 / np.diag(mob)
    if D is None:
        damp = np.zeros_like(mass)
    else:
        D = np.diag(D) if np.ndim(D) == 1 else np.asarray(D, float)
        J_bar = MinvJt @ np.linalg.inv(mob)
        damp = mass * np.diag(MinvJt.T @ D @ J_bar)
    return AxisParameters(mass, np.diag(G).copy(), damp)
