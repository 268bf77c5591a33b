"""The step check: the longest stable step of the plant's explicit integration.

The plant is linearised at a posture, at rest: the friction's slope at zero
velocity per joint (viscous b and Coulomb f_c/v_s) and a plane wall's contact
stiffness at the tool. Every eigenvalue μ of M q̈ + C q̇ + K q = 0 must give
|R(h μ)| ≤ 1 for the explicit method's stability function R; ``imex``
(:mod:`hybrid_impedance.plants.integrators`) checks only what it integrates
explicitly and decides here which joints' friction goes implicit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .integrators import SCHEMES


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
        robot: a :class:`~hybrid_impedance.robot.model.RobotModel`.
        friction: a :class:`~hybrid_impedance.robot.model.Friction` with (n,) arrays.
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
