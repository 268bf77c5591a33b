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

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np


def _posv(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
    from scipy.linalg.lapack import dposv  # on first use: scipy.linalg costs ~0.4 s to import

    return dposv(A, b)[1:]

Derivative = Callable[[np.ndarray], np.ndarray]
Retract = Callable[[np.ndarray, float, np.ndarray], np.ndarray]

#: The schemes :func:`step` knows, and whether each treats friction implicitly.
SCHEMES = {"rk4": False, "euler": False, "imex": True}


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


def euler_step(f: Derivative, y: np.ndarray, h: float, retract: Retract = flat_retract,
               k1: np.ndarray | None = None) -> np.ndarray:
    """One explicit Euler step of ẏ = f(y)."""
    return retract(y, h, f(y) if k1 is None else k1)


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


# ------------------------------------------------------------------------ the step check


def _stability(method: str, z: np.ndarray) -> np.ndarray:
    """|R(z)| of the explicit method's stability function."""
    if method == "euler":
        return np.abs(1.0 + z)
    return np.abs(1.0 + z + z * z / 2.0 + z ** 3 / 6.0 + z ** 4 / 24.0)


@dataclass(frozen=True)
class LinearTerm:
    """A linear(ised) force term of the plant, for the step check.

    Attributes:
        name: what it is, for messages (e.g. ``"Coulomb friction f_c/v_s"``).
        joint: the joint it acts on, or None (e.g. the wall, through the tool).
        damping: (n, n) N·m·s/rad, the term's −∂τ/∂q̇ (or None).
        stiffness: (n, n) N·m/rad, the term's −∂τ/∂q (or None).
        friction: a joint-friction term (integrated implicitly, so not checked,
            by ``imex``).
        value: the term's coefficient, with its unit, for messages.
    """

    name: str
    joint: str | None
    damping: np.ndarray | None = None
    stiffness: np.ndarray | None = None
    friction: bool = False
    value: str = ""


@dataclass(frozen=True)
class StepLimit:
    """The longest stable step of an explicit integration and what limits it.

    Attributes:
        h_max: s (inf when nothing limits it).
        term: the limiting term alone (None when nothing limits).
        h_term: the longest stable step with that term alone, s.
    """

    h_max: float
    term: LinearTerm | None
    h_term: float


def _h_max(M: np.ndarray, C: np.ndarray, K: np.ndarray, method: str) -> float:
    """Longest h with |R(h μ)| ≤ 1 for every eigenvalue μ of the linear system.

    The system is M q̈ + C q̇ + K q = 0, in first-order form.
    """
    n = len(M)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    mu = np.linalg.eigvals(A)
    mu = mu[np.abs(mu) > 1e-9 * max(1.0, float(np.max(np.abs(mu))))]
    if not mu.size:
        return np.inf
    # Along each ray h μ, the first h where |R| exceeds 1 (the regions of RK4
    # and Euler are connected and contain a segment of every stable ray).
    s = np.linspace(0.0, 4.0, 4001)[1:]
    bad = _stability(method, s[:, None] * (mu / np.abs(mu))[None, :] * 1.0) > 1.0 + 1e-9
    first = np.where(bad.any(axis=0), s[np.argmax(bad, axis=0)], np.inf)
    return float(np.min(first / np.abs(mu)))


def step_limit(M: np.ndarray, terms: Sequence[LinearTerm], method: str) -> StepLimit:
    """The longest stable step of an explicit scheme on the linearised plant.

    Only the terms the scheme integrates explicitly are checked
    (``imex`` leaves out the friction, integrated by backward
    Euler, which is stable at any step). The limiting term is the one whose
    own longest stable step is shortest.

    Args:
        M: (n, n) joint-space inertia at the posture checked.
        terms: the linear terms (friction per joint and kind, contact, ...).
        method: ``rk4``, ``euler`` or ``imex``.
    """
    explicit = "euler" if method == "euler" else "rk4"
    checked = [t for t in terms if not (t.friction and SCHEMES.get(method, False))]
    n = len(M)
    if not checked:
        return StepLimit(np.inf, None, np.inf)

    def total(ts, attr):
        out = np.zeros((n, n))
        for t in ts:
            a = getattr(t, attr)
            if a is not None:
                out += a
        return out

    h_all = _h_max(M, total(checked, "damping"), total(checked, "stiffness"), explicit)
    if not np.isfinite(h_all):
        return StepLimit(np.inf, None, np.inf)
    alone = [_h_max(M, total([t], "damping"), total([t], "stiffness"), explicit)
             for t in checked]
    i = int(np.argmin(alone))
    return StepLimit(h_all, checked[i], alone[i])


def friction_terms(joint_names: Sequence[str], viscous: np.ndarray, coulomb: np.ndarray,
                   smoothing_velocity: float) -> list[LinearTerm]:
    """The joint friction's slope at zero velocity, one term per joint and kind.

    Viscous b and Coulomb f_c/v_s (the tanh's slope at v = 0, its steepest).
    """
    n = len(joint_names)
    out = []
    for i, name in enumerate(joint_names):
        for kind, val, shown in (
                ("viscous friction b", float(viscous[i]), f"{viscous[i]:.3g} N·m·s/rad"),
                ("Coulomb friction f_c/v_s", float(coulomb[i]) / smoothing_velocity,
                 f"{coulomb[i]:.3g} N·m / {smoothing_velocity:.3g} rad/s = "
                 f"{coulomb[i] / smoothing_velocity:.3g} N·m·s/rad")):
            if val > 0:
                D = np.zeros((n, n))
                D[i, i] = val
                out.append(LinearTerm(kind, name, damping=D, friction=True, value=shown))
    return out


def _joint_names(robot) -> list[str]:
    names = list(robot.joint_names)
    return names if len(names) == robot.n else [f"q_{k + 1}" for k in range(robot.n)]


def linear_terms(robot, friction, q: np.ndarray, wall=None) -> list[LinearTerm]:
    """The plant's linearised terms at q, at rest.

    Friction per joint and kind (:func:`friction_terms`) and, for a plane
    wall with ``normal``, ``Ke1`` and ``Ke2``, its contact stiffness along
    the normal at the tool,
    J_linᵀ n (K_e1 + K_e2) nᵀ J_lin (N·m/rad).
    """
    terms = friction_terms(_joint_names(robot), np.broadcast_to(friction.viscous, (robot.n,)),
                           np.broadcast_to(friction.coulomb, (robot.n,)),
                           float(friction.smoothing_velocity))
    if wall is not None and all(hasattr(wall, a) for a in ("normal", "Ke1", "Ke2")):
        k = float(wall.Ke1) + float(wall.Ke2)
        Jn = np.asarray(wall.normal, float) @ robot.tool_jacobian(q)[:3]
        terms.append(LinearTerm("wall contact stiffness K_e1 + K_e2 (at the tool, along the "
                                "normal)", None, stiffness=k * np.outer(Jn, Jn),
                                value=f"{k:.3g} N/m"))
    return terms


#: A joint's friction goes implicit when explicit RK4 would need steps shorter
#: than h / IMPLICIT_SAFETY for it (so the explicit rest keeps a 2× margin).
IMPLICIT_SAFETY = 0.5


def implicit_joints(M: np.ndarray, terms: Sequence[LinearTerm], names: Sequence[str],
                    h: float) -> np.ndarray:
    """Which joints' friction ``imex`` integrates implicitly at step h.

    Greedy: while explicit RK4 on the remaining terms needs a step shorter than
    h / IMPLICIT_SAFETY and a friction term limits it, that term's joint goes
    implicit. Joints whose friction is not stiff stay in the RK4 step, where
    they are integrated to fourth order with no splitting error (with none
    stiff, the scheme is RK4 exactly).

    Returns:
        (n,) bool mask, True where the friction is implicit.
    """
    mask = np.zeros(len(names), dtype=bool)
    while True:
        rest = [t for t in terms if not (t.friction and t.joint is not None
                                         and mask[list(names).index(t.joint)])]
        lim = step_limit(M, rest, "rk4")
        if h <= IMPLICIT_SAFETY * lim.h_max or lim.term is None or not lim.term.friction:
            return mask
        mask[list(names).index(str(lim.term.joint))] = True


def check_integration_step(robot, friction, q: np.ndarray, h: float, method: str,
                           wall=None) -> StepLimit:
    """Refuse a fixed step on which the scheme's explicit part is unstable.

    Linearises the plant at the posture q, at rest: the friction's slope at
    zero velocity (its steepest: viscous b and Coulomb f_c/v_s, per joint) and,
    for a plane wall with stiffnesses ``Ke1``/``Ke2``, its contact stiffness
    along the normal at the tool, J_linᵀ n (K_e1 + K_e2) nᵀ J_lin. Every
    eigenvalue μ of M q̈ + C q̇ + K q = 0 must give |R(h μ)| ≤ 1 for the
    explicit method's stability function R; ``imex`` checks
    only what it integrates explicitly (the friction is backward Euler). Beyond
    the limit a light joint chatters in a numerical limit cycle instead of
    sticking: silently wrong physics. A necessary condition at one posture,
    not a proof for the whole run.

    Args:
        robot: a :class:`~hybrid_impedance.model.RobotModel`.
        friction: a :class:`~hybrid_impedance.model.Friction` with (n,) arrays.
        q: (nq,) the posture, e.g. the start.
        h: the integration step, s.
        method: the scheme.
        wall: the environment (its contact stiffness is checked when it has
            ``normal``, ``Ke1`` and ``Ke2``).

    Returns:
        The step limit (for reports).

    Raises:
        ParameterError: on ``h``, naming the joint and the term that limit the step.
    """
    from .errors import ParameterError

    names = _joint_names(robot)
    terms = linear_terms(robot, friction, q, wall)
    M = robot.mass_matrix(q)
    if SCHEMES.get(method, False):
        mask = implicit_joints(M, terms, names, h)
        terms = [t for t in terms
                 if not (t.friction and t.joint is not None and mask[names.index(t.joint)])]
    lim = step_limit(M, terms, "euler" if method == "euler" else "rk4")
    if h > lim.h_max and lim.term is not None:  # a finite limit has a limiting term
        t = lim.term
        where = f"on joint '{t.joint}'" if t.joint is not None else "on the arm"
        inertia = ""
        if t.joint is not None:
            i = names.index(t.joint)
            inertia = f", against {1.0 / np.linalg.inv(M)[i, i]:.3g} kg·m² of inertia"
        fix = ("a shorter integration_step" if method == "imex" else
               "simulation.integrator: imex (the friction integrated "
               "implicitly, stable at any step: docs/arms.md), a shorter integration_step "
               "or a larger robot.friction.smoothing_velocity")
        raise ParameterError(
            "h", f"{h:.3g} s is too long for explicit {'rk4' if method != 'euler' else method}"
            f" ({method}): the {t.name} {where} ({t.value}{inertia}) limits it, stable only "
            f"for steps <= {lim.h_max:.3g} s ({lim.h_term:.3g} s with that term alone); "
            f"use {fix}")
    return lim
