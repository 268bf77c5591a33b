"""Fixed-step integrators of the plant, independent of how the plant is organised.

Everything here takes plain callbacks and arrays, so it plugs into any plant
structure:

- ``f(y) -> ẏ``: the derivative of the stacked state y = [q (nq); v (nv); s (ns)],
  returned in the tangent space, ẏ = [v (nv); v̇ (nv); ṡ (ns)];
- ``retract(y, c, k)``: y moved by c·k along the tangent k (for configurations
  on a manifold, ``pin.integrate``); :func:`flat_retract` is ``y + c k``.

Three schemes (``simulation.integrator``):

``rk4``
    classical fourth-order Runge–Kutta on the whole right-hand side (the
    paper's reproduction; explicit, so the friction's steep slope near zero
    velocity bounds the step: see :func:`step_limit`).
``euler``
    explicit Euler.
``imex``
    the joints whose friction is stiff at the step (:func:`implicit_joints`,
    decided once at the start posture) get their friction implicitly, by
    Ascher–Ruuth–Spiteri's ARS(3,4,3) IMEX Runge–Kutta (:func:`imex_step`):
    third order, the implicit part L-stable and stiffly accurate, each
    implicit stage a Newton solve on a strictly convex energy (unique, always
    found) that already holds the stage's explicit forces, so a joint that
    sticks is held by exactly the friction that balances them, at any step.
    With no stiff joint (the paper's arm, the UR5) it is RK4 exactly. Why not
    a linearly implicit (Rosenbrock/W) step or MuJoCo-style implicit damping
    (M + h D): both freeze ∂d/∂v at the start of the step, and the tanh's
    slope changes by f_c/v_s across a band only v_s wide, so the frozen slope
    is wrong whenever a joint enters or leaves the band within a step. Why not
    an operator split (:func:`split_step`, kept for comparison): it lets the
    explicit forces act with the friction off for a step, so a sticking joint
    creeps by h²a/2 per step (measured 5000× the IMEX error, docs/arms.md).

On configuration spaces: a continuous joint's q is (cos θ, sin θ), its
velocity θ̇; ``retract`` applies ``pin.integrate``. For the joints of a fixed-
base arm (revolute, continuous, prismatic) the group is abelian, so RK4
stages taken from the step's start point with ``pin.integrate`` are RK4 in
the joint angles exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, get_args

import numpy as np


def _posv(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
    from scipy.linalg.lapack import dposv  # on first use: scipy.linalg costs ~0.4 s to import

    return dposv(A, b)[1:]

Derivative = Callable[[np.ndarray], np.ndarray]
Retract = Callable[[np.ndarray, float, np.ndarray], np.ndarray]

#: The plant's integration schemes (``simulation.integrator``): the one list of their names.
Integrator = Literal["rk4", "euler", "imex"]
INTEGRATOR_NAMES: tuple[str, ...] = get_args(Integrator)
#: Whether each scheme treats friction implicitly, in the order of :data:`Integrator`.
SCHEMES = dict(zip(INTEGRATOR_NAMES, (False, False, True), strict=True))


def flat_retract(y: np.ndarray, c: float, k: np.ndarray) -> np.ndarray:
    """Y + c·k (configurations in a vector space: nq = nv)."""
    return y + c * k


def manifold_retract(nq: int, nv: int,
                     integrate_q: Callable[[np.ndarray, np.ndarray, float], np.ndarray]
                     ) -> Retract:
    """A retraction of the stacked state whose configuration part is ``integrate_q``.

    Args:
        nq, nv: sizes of the configuration and of the velocity.
        integrate_q: (q (nq,), v (nv,), h) -> the configuration reached from q
            at velocity v after h, e.g. ``lambda q, v, h: pin.integrate(model, q, h * v)``.
    """
    def retract(y, c, k):
        out = np.empty_like(y)
        out[:nq] = integrate_q(y[:nq], k[:nv], c)
        out[nq:] = y[nq:] + c * k[nv:]
        return out
    return retract


def rk4_step(f: Derivative, y: np.ndarray, h: float, retract: Retract = flat_retract,
             k1: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step of ẏ = f(y); k1 is f(y) when already known."""
    k1 = f(y) if k1 is None else k1
    k2 = f(retract(y, 0.5 * h, k1))
    k3 = f(retract(y, 0.5 * h, k2))
    k4 = f(retract(y, h, k3))
    return retract(y, h / 6.0, k1 + 2.0 * (k2 + k3) + k4)


FrictionLaw = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def implicit_friction_velocity(M: np.ndarray, v0: np.ndarray, c: float,
                               friction: FrictionLaw, v_guess: np.ndarray | None = None,
                               *, tol: float = 1e-12, max_iter: int = 60) -> np.ndarray:
    """Backward Euler over c of the friction sub-flow M v̇ = −d(v).

    It is the v with r(v) = M (v − v0) + c d(v) = 0.

    That v minimises the strictly convex E(v) = ½ (v − v0)ᵀ M (v − v0) +
    c Σ D_i(v_i), D_i' = d_i (d monotone, M positive definite), so it is
    unique; Newton's method with step halving on ‖r‖ finds it.

    Args:
        M: (n, n) joint-space inertia, kg·m² (symmetric positive definite).
        v0: (n,) velocity at the start, rad/s.
        c: the sub-step, s.
        friction: v -> (d(v) (n,) N·m, ∂d/∂v per joint (n,) N·m·s/rad); d acts
            joint by joint.
        v_guess: where Newton starts (default v0).
    """
    v = v0.copy() if v_guess is None else v_guess.copy()
    d, g = friction(v)
    r = M @ (v - v0) + c * d
    Mv0 = M @ v0
    scale = tol * tol * (1.0 + float(Mv0 @ Mv0))  # squared 2-norms: one BLAS call each
    norm = float(r @ r)
    diag = np.arange(len(v))
    for _ in range(max_iter):
        if norm <= scale:
            break
        H = M.copy()
        H[diag, diag] += c * g
        # H is symmetric positive definite: LAPACK's Cholesky solve, without
        # numpy.linalg.solve's per-call overhead (this runs 4-8 times a step)
        dv, info = _posv(H, -r)
        if info:
            dv = np.linalg.solve(H, -r)
        step = 1.0
        while True:
            cand = v + step * dv
            d, g = friction(cand)
            r_c = M @ (cand - v0) + c * d
            n_c = float(r_c @ r_c)
            if n_c < norm or step < 1e-6:
                break
            step *= 0.5
        v, r, norm = cand, r_c, n_c
    return v


#: Alexander's two-stage SDIRK (L-stable, second order, stiffly accurate).
_GAMMA = 1.0 - 0.5 * np.sqrt(2.0)


def friction_substep(M: np.ndarray, v0: np.ndarray, h: float,
                     friction: FrictionLaw) -> np.ndarray:
    """The friction sub-flow M v̇ = −d(v) over h by a two-stage SDIRK.

    L-stable, second order: two backward-Euler solves of γh, γ = 1 − √2/2.
    """
    c = _GAMMA * h
    v1 = implicit_friction_velocity(M, v0, c, friction)
    k1 = (v1 - v0) / c                      # = −M⁻¹ d(v1)
    w = v0 + (1.0 - _GAMMA) * h * k1
    return implicit_friction_velocity(M, w, c, friction, v_guess=v0 + h * k1)


def split_step(f_free: Derivative, y: np.ndarray, h: float, nq: int, nv: int,
               mass_matrix: Callable[[np.ndarray], np.ndarray], friction: FrictionLaw,
               retract: Retract = flat_retract) -> np.ndarray:
    """One step of the operator split (Strang, second order).

    Kept for comparison with :func:`imex_step`, which ``imex`` uses:
    friction over h/2 (:func:`friction_substep`), the rest over h (RK4 on
    ``f_free``, the derivative without friction), friction over h/2.

    Args:
        f_free: ẏ without the joint friction.
        nq, nv: configuration and velocity sizes (y = [q; v; s]).
        mass_matrix: q -> M(q) (nv, nv), symmetric.
        friction: v -> (d(v), ∂d/∂v per joint), see :func:`implicit_friction_velocity`.
    """
    y = y.copy()
    v = slice(nq, nq + nv)
    y[v] = friction_substep(mass_matrix(y[:nq]), y[v], 0.5 * h, friction)
    y = rk4_step(f_free, y, h, retract)
    y[v] = friction_substep(mass_matrix(y[:nq]), y[v], 0.5 * h, friction)
    return y


#: Ascher, Ruuth & Spiteri's (1997) ARS(3,4,3) IMEX Runge–Kutta: third order, the
#: implicit part L-stable and stiffly accurate (γ the root of 6γ³ − 18γ² + 9γ − 1 in
#: (1/6, 1/2)), the explicit part stable on the imaginary axis up to |h ω| = √3.
_G3 = 0.4358665215
_B1 = -1.5 * _G3 ** 2 + 4.0 * _G3 - 0.25
_B2 = 1.5 * _G3 ** 2 - 5.0 * _G3 + 1.25
_ARS_E = ((), (_G3,), (0.3212788860, 0.3966543747), (-0.105858296, 0.5529291479, 0.5529291479))
_ARS_I = ((), (0.0,), (0.0, 0.5 * (1.0 - _G3)), (0.0, _B1, _B2))
_ARS_B = (0.0, _B1, _B2, _G3)


def imex_step(f_free: Derivative, y: np.ndarray, h: float, nq: int, nv: int,
              mass_matrix: Callable[[np.ndarray], np.ndarray], friction: FrictionLaw,
              retract: Retract = flat_retract) -> np.ndarray:
    """One ARS(3,4,3) step: the friction implicit, everything else explicit.

    Each implicit stage solves M(q_i) (v_i − w_i) + γ h d(v_i) = 0 by
    :func:`implicit_friction_velocity`, where w_i already holds the stage's
    explicit forces (torque, gravity, contact), so a joint that sticks is held
    by exactly the friction that balances them (no splitting error). q is
    explicit (q̇ = v), so M(q_i) is known before each solve.

    Args:
        f_free: ẏ without the implicit friction (tangent of y = [q; v; s]).
        nq, nv: configuration and velocity sizes.
        mass_matrix: q -> M(q) (nv, nv), symmetric.
        friction: v -> (d(v), ∂d/∂v per joint) of the implicit part.
    """
    v = slice(nv, 2 * nv)          # the velocity in a tangent vector
    vy = slice(nq, nq + nv)        # ... and in the state
    F = [f_free(y)]
    G: list[np.ndarray] = [np.zeros_like(F[0])]
    Yi = y
    for i in range(1, 4):
        inc = h * sum(a * Fj for a, Fj in zip(_ARS_E[i], F))
        for a, Gj in zip(_ARS_I[i], G):
            if a:
                inc = inc + (h * a) * Gj
        Yi = retract(y, 1.0, np.asarray(inc))
        w = Yi[vy].copy()
        Yi[vy] = implicit_friction_velocity(mass_matrix(Yi[:nq]), w, _G3 * h, friction)
        g = np.zeros_like(F[0])
        g[v] = (Yi[vy] - w) / (_G3 * h)   # = −M⁻¹ d(v_i), without forming M⁻¹
        G.append(g)
        F.append(f_free(Yi))
    # b equals the implicit tableau's last row: only the explicit part remains
    return retract(Yi, 1.0, np.asarray(h * sum((b - a) * Fj for b, a, Fj in
                                               zip(_ARS_B, (*_ARS_E[3], 0.0), F))))
