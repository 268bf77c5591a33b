"""Kernels of the controller: the outer hybrid impedance law and the inner inverse dynamics.

Eq 10–15 of the paper, with the dynamically consistent, damped task inverse
of :class:`~hybrid_impedance.control.controller.TaskInverse`. Shapes: n joints, m task
axes; J (6, n) the tool Jacobian in world axes at the tool; P (m, 6) the
task's selection of the task-frame twist.

The controller's record of one step (``out``, (n + 9m + 2,)) is laid out as
:data:`OUT_FIELDS`: τ (n) then x, ẋ, e, ė, ẍ_t, Φ, x_t, f_e, ε (m each), then
σ_min and the damping λ² (:func:`out_slots`).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from . import kernel
from . import network as _net
from .linalg import cholesky, cholesky_solve, row_svd

#: The fields of a step's record after τ (n): m values each, then two scalars. ``eps``
#: is ε of the interval that ended at this step (eq 18, 20; zero on the first step).
OUT_FIELDS = ("x", "dx", "e", "de", "xdd_t", "phi", "x_t", "f_e", "eps")

#: Start offsets of a step's record: each field of :data:`OUT_FIELDS` (m values), then
#: σ_min and λ² (one each), and its size.
OutSlots = namedtuple("OutSlots", ("x", "dx", "e", "de", "xdd_t", "phi", "x_t", "f_e", "eps",
                                   "sigma_min", "damping", "end"))


@kernel
def out_slots(n, m):  # pragma: no cover - compiled
    """Offsets of a step's record for n joints and m task axes (:class:`OutSlots`)."""
    return OutSlots(n, n + m, n + 2 * m, n + 3 * m, n + 4 * m, n + 5 * m, n + 6 * m,
                    n + 7 * m, n + 8 * m, n + 9 * m, n + 9 * m + 1, n + 9 * m + 2)


@kernel
def lambda2(sigma, threshold, max_damping):  # pragma: no cover - compiled
    """λ² of a singular direction (SingularityDamping): 0 at and above the threshold."""
    if sigma >= threshold:
        return 0.0
    r = sigma / threshold
    return max_damping * max_damping * (1.0 - r * r)


@kernel
def task_inverse(Jt, M, threshold, max_damping, LM, MJt, LA):  # pragma: no cover
    """The damped, dynamically consistent task inverse of J_t (m, n) under M (n, n).

    A = J_t M⁻¹ J_tᵀ + Σ λ_i² c_i u_i u_iᵀ (the singular directions below the
    threshold, c_i = v_iᵀ M⁻¹ v_i), Λ̂ = A⁻¹ kept as its Cholesky factor.

    Args:
        LM: (n, n) out, Cholesky factor of M; MJt: (n, m) out, M⁻¹ J_tᵀ;
        LA: (m, m) out, Cholesky factor of A.

    Returns:
        (σ_min of J_t, λ² of its direction, True unless A is singular).
    """
    m, n = Jt.shape
    if not cholesky(M, LM):
        return 0.0, 0.0, False
    for j in range(m):
        cholesky_solve(LM, Jt[j].copy(), MJt[:, j])
    U, s, Vt = np.empty((m, m)), np.empty(m), np.empty((m, n))
    row_svd(Jt, U, s, Vt)
    sigma = s[m - 1]
    A = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for p in range(n):
                acc += Jt[i, p] * MJt[p, j]
            A[i, j] = acc
    lam2 = lambda2(sigma, threshold, max_damping)
    if lam2 > 0.0:  # rare: damp the directions below the threshold
        y = np.empty(n)
        for i in range(m):
            if s[i] < threshold:
                cholesky_solve(LM, Vt[i].copy(), y)
                c = 0.0
                for p in range(n):
                    c += Vt[i, p] * y[p]
                w = lambda2(s[i], threshold, max_damping) * c
                for a in range(m):
                    for b in range(m):
                        A[a, b] += w * U[a, i] * U[b, i]
    return sigma, lam2, cholesky(A, LA)


# ------------------------------------------------------------------ the control step


@kernel
def task_rows(P, lin, ang, out):  # pragma: no cover - compiled
    """Out (m,) = P_lin lin + P_rot ang: a world 6-vector [lin; ang] on the task's rows."""
    for i in range(P.shape[0]):
        a = 0.0
        for r in range(3):
            a += P[i, r] * lin[r]
        for r in range(3):
            a += P[i, 3 + r] * ang[r]
        out[i] = a


@kernel
def task_coordinates(P, p_task, R_task, p, rot, x):  # pragma: no cover - compiled
    """Task coordinates x (m,): P_lin (p − p_task) + P_rot R_task rot, rot = log(R_taskᵀ R)."""
    d, w = np.empty(3), np.empty(3)
    for r in range(3):
        d[r] = p[r] - p_task[r]
        w[r] = R_task[r, 0] * rot[0] + R_task[r, 1] * rot[1] + R_task[r, 2] * rot[2]
    task_rows(P, d, w, x)


@kernel
def task_coordinates_batch(P, p_task, R_task, p, rot, x):  # pragma: no cover - compiled
    """:func:`task_coordinates` of every row: p (N, 3), rot (N, 3) into x (N, m)."""
    for k in range(p.shape[0]):
        task_coordinates(P, p_task, R_task, p[k], rot[k], x[k])


@kernel
def rotation_pair(R_task, R, R_ref, A, B):  # pragma: no cover - compiled
    """A = R_taskᵀ R and B = R_ref Rᵀ (3, 3): the rotations whose logs the task's rows use."""
    for i in range(3):
        for j in range(3):
            A[i, j] = R_task[0, i] * R[0, j] + R_task[1, i] * R[1, j] + R_task[2, i] * R[2, j]
            B[i, j] = R_ref[i, 0] * R[j, 0] + R_ref[i, 1] * R[j, 1] + R_ref[i, 2] * R[j, 2]


@kernel
def task_error(P, p_ref, p, rot, e):  # pragma: no cover - compiled
    """E = x_d − x (m,): P_lin (p_ref − p) + P_rot rot (rot: log(R_ref Rᵀ), eq 12)."""
    d = np.empty(3)
    for r in range(3):
        d[r] = p_ref[r] - p[r]
    task_rows(P, d, rot, e)


@kernel
def finite_difference(v, v_prev, dt, a):  # pragma: no cover - compiled
    """A = (v − v_prev) / dt, the mean acceleration over the interval (eq 21's ẍ)."""
    for i in range(v.size):
        a[i] = (v[i] - v_prev[i]) / dt


# ------------------------------------------------------------------ the controller's workspace
#
# One flat vector Wc holds the controller's parameters and state between steps:
# a header of scalars (the C_* slots below), then the arrays of :class:`CSlots`
# (:func:`cslots` gives their offsets):
#
#   P (m × 6)  G (6 × m: [1/M_d, F, M_d I, B_d I, K_d I, B_d])  p_task (3)
#   K_ns (n)  B_ns (n)  q_posture ⊖ q (n)
#   x_t (m)  ẋ_t (m)  ẍ_t(prev) (m)  ẋ(prev) (m)  ε (m)  J_t (m × n)  rot (6)  R_task (9)
#
# ``rot`` = [log(R_taskᵀ R); log(R_ref Rᵀ)], written by Python (Pinocchio's log3)
# when the task has a rotational axis, zero otherwise. A reference row is
# [p_ref (3); v_ref (6); a_ref (6); f_d (m)], world axes.

#: Header slots of Wc: joints n, task axes m, 1.0 with a posture impedance, 1.0 when the
#: kernel estimates ẍ itself (the finite difference of the measured ẋ, eq 21; 0.0: a
#: Python estimator writes ε), the period dt (s), 1.0 once the first step ran, the
#: singularity threshold σ and the damping λ_max.
C_N, C_M, C_NULLSPACE, C_ESTIMATE, C_DT, C_STARTED, C_SIGMA, C_LAMBDA = range(8)
CHEADER = 8

#: Start offsets of Wc's arrays (see the layout above), and its end.
CSlots = namedtuple("CSlots", ("P", "G", "p_task", "K_ns", "B_ns", "dq_ns", "x_t", "dx_t",
                               "xdd_prev", "dx_prev", "eps", "Jt", "rot", "R_task", "end"))


@kernel
def cslots(n, m):  # pragma: no cover - compiled
    """Offsets of Wc's arrays for n joints and m task axes (:class:`CSlots`)."""
    P = CHEADER
    G = P + 6 * m
    pt = G + 6 * m
    K = pt + 3
    B = K + n
    dqn = B + n
    xt = dqn + n
    dxt = xt + m
    xdd = dxt + m
    dxp = xdd + m
    eps = dxp + m
    Jt = eps + m
    rot = Jt + m * n
    Rt = rot + 6
    return CSlots(P, G, pt, K, B, dqn, xt, dxt, xdd, dxp, eps, Jt, rot, Rt, Rt + 9)


@kernel
def outer_law(Wc, J, dq, p, ref, w_e, out):  # pragma: no cover - compiled
    """Task signals and the outer law's target acceleration ẍ_t (eq 11, 13, 14).

    eq 11 on force rows, M_d ẍ + B_d ẋ = f_d − f_e, and eq 13 on impedance rows,
    ẍ_d + M_d⁻¹ (B_d ė + K_d e), as one masked expression:
    M_d ẍ_t = −B_d ẋ + F (f_d − f_e) + I (M_d ẍ_d + B_d ẋ_d + K_d e), with F, I
    the 0/1 masks of the two subspaces. From the second step on, ε of the
    interval just ended (eq 18, 20, 21) when the kernel estimates the
    acceleration, and x_t advanced by the double integral of the last ẍ_t.

    Args:
        Wc: the controller's workspace (J_t written, state advanced).
        J, dq: (6, n) Jacobian and (n,) joint velocity; p: (3,) tool position, m.
        ref: (15 + m,) the reference row; w_e: (6,) the measured wrench.
        out: the step's record (:data:`OUT_FIELDS`); x … ẍ_t, x_t, f_e, ε written.
    """
    n, m = int(Wc[C_N]), int(Wc[C_M])
    o = cslots(n, m)
    rs = out_slots(n, m)
    P = Wc[o.P:o.G].reshape((m, 6))
    G = Wc[o.G:o.p_task].reshape((6, m))
    Jt = Wc[o.Jt:o.rot].reshape((m, n))
    rot = Wc[o.rot:o.R_task]
    dt = Wc[C_DT]
    x, dx, e, de = out[rs.x:rs.dx], out[rs.dx:rs.e], out[rs.e:rs.de], out[rs.de:rs.xdd_t]
    xdd, x_t, f_e = out[rs.xdd_t:rs.phi], out[rs.x_t:rs.f_e], out[rs.f_e:rs.eps]
    for i in range(m):
        for j in range(n):
            acc = 0.0
            for r in range(6):
                acc += P[i, r] * J[r, j]
            Jt[i, j] = acc
    task_coordinates(P, Wc[o.p_task:o.K_ns], Wc[o.R_task:o.end].reshape((3, 3)), p, rot[:3], x)
    task_error(P, ref[:3], p, rot[3:], e)
    for i in range(m):
        v = 0.0
        for j in range(n):
            v += Jt[i, j] * dq[j]
        dx[i] = v
        vt, at, fe = 0.0, 0.0, 0.0
        for r in range(6):
            vt += P[i, r] * ref[3 + r]
            at += P[i, r] * ref[9 + r]
            fe += P[i, r] * w_e[r]
        de[i], f_e[i] = vt - v, fe
        # eq 11 (force rows) and eq 13 (impedance rows), in the task order of eq 14
        xdd[i] = G[0, i] * (G[1, i] * (ref[15 + i] - fe) + G[2, i] * at + G[3, i] * vt
                            + G[4, i] * e[i] - G[5, i] * v)
    CS = Wc[o.x_t:o.Jt]  # x_t, ẋ_t, ẍ_t(prev), ẋ(prev), ε
    if Wc[C_STARTED] != 0.0:
        if Wc[C_ESTIMATE] == 1.0:  # ε = ẍ_t(prev) − (ẋ − ẋ_prev)/dt (eq 18, 21)
            a = np.empty(m)
            finite_difference(dx, CS[3 * m:4 * m], dt, a)
            for i in range(m):
                CS[4 * m + i] = CS[2 * m + i] - a[i]
        for i in range(m):
            # x_t: double integral of ẍ_t over the interval just ended
            CS[i] = CS[i] + dt * CS[m + i] + 0.5 * (dt * dt) * CS[2 * m + i]
            CS[m + i] = CS[m + i] + dt * CS[2 * m + i]
    for i in range(m):
        CS[3 * m + i] = dx[i]
        x_t[i] = CS[i]
        out[rs.eps + i] = CS[4 * m + i]  # the interval's ε in the record (a Python
        # estimator's ε replaces it: HybridImpedanceController.step_into)


@kernel
def inverse_dynamics(Wc, M, h, J, jdq, dq, w_e, out):  # pragma: no cover - compiled
    """Eq 15 in joint space with the damped, dynamically consistent inverse.

    τ = J_tᵀ Λ̂ (ẍ_t + Φ − P J̇q̇) + ĥ + Jᵀ w_e + N̂ᵀ τ_0, N̂ᵀ τ_0 = τ_0 − J_tᵀ Λ̂ J_t M̂⁻¹ τ_0,
    τ_0 = K (q_posture ⊖ q) − B q̇ on redundant arms with a posture (zero otherwise).

    Args:
        Wc: the controller's workspace (J_t from :func:`outer_law`; ẍ_t(prev) ← ẍ_t).
        M: (n, n) M̂ (its upper triangle is read); h: (n,) ĥ; J: (6, n); jdq: (6,)
            J̇q̇; dq: (n,); w_e: (6,).
        out: the step's record; τ, σ_min, λ² written, ẍ_t and Φ read.

    Returns:
        False when the task Jacobian is singular and the damping is off.
    """
    n, m = int(Wc[C_N]), int(Wc[C_M])
    o = cslots(n, m)
    rs = out_slots(n, m)
    P = Wc[o.P:o.G].reshape((m, 6))
    Jt = Wc[o.Jt:o.rot].reshape((m, n))
    LM, MJt, LA = np.empty((n, n)), np.empty((n, m)), np.empty((m, m))
    sigma, lam2, ok = task_inverse(Jt, M, Wc[C_SIGMA], Wc[C_LAMBDA], LM, MJt, LA)
    out[rs.sigma_min] = sigma
    out[rs.damping] = lam2
    Wc[C_STARTED] = 1.0
    if not ok:
        return False
    xdd, phi = out[rs.xdd_t:rs.phi], out[rs.phi:rs.x_t]
    F = np.empty(m)
    for i in range(m):
        a = 0.0
        for r in range(6):
            a += P[i, r] * jdq[r]
        F[i] = xdd[i] + phi[i] - a
        Wc[o.xdd_prev + i] = xdd[i]
    cholesky_solve(LA, F, F)
    tau = out[:n]
    for j in range(n):
        t = 0.0
        for i in range(m):
            t += Jt[i, j] * F[i]
        w = 0.0
        for r in range(6):
            w += J[r, j] * w_e[r]
        tau[j] = t + h[j] + w                     # eq 15 in joint space
    if Wc[C_NULLSPACE] != 0.0:
        Kn, Bn, dqn = Wc[o.K_ns:o.B_ns], Wc[o.B_ns:o.dq_ns], Wc[o.dq_ns:o.x_t]
        tau0 = np.empty(n)
        for j in range(n):
            tau0[j] = Kn[j] * dqn[j] - Bn[j] * dq[j]
        b = np.empty(m)
        for i in range(m):
            a = 0.0
            for j in range(n):
                a += MJt[j, i] * tau0[j]
            b[i] = a
        cholesky_solve(LA, b, b)
        for j in range(n):
            t = 0.0
            for i in range(m):
                t += Jt[i, j] * b[i]
            tau[j] += tau0[j] - t
    return True


@kernel
def control_step(Wc, S, hp, J, jdq, M, h, p, dq, ref, w_e, out):  # pragma: no cover
    """A whole control step with the compiled compensator: eq 11–15 and 16–26 in one call.

    :func:`outer_law`; then, from the second step on, the network's update on ε
    (:func:`~hybrid_impedance.kernels.network.update`); its output Φ for x_t
    (:func:`~hybrid_impedance.kernels.network.output`; Φ = 0 when S is empty:
    no compensator); :func:`inverse_dynamics`.

    Args:
        S, hp: the network's state and parameters (:mod:`.network`), or empty.
        The others as in :func:`outer_law` and :func:`inverse_dynamics`.

    Returns:
        False when the task Jacobian is singular and the damping is off.
    """
    n, m = int(Wc[C_N]), int(Wc[C_M])
    o = cslots(n, m)
    rs = out_slots(n, m)
    started = Wc[C_STARTED] != 0.0
    outer_law(Wc, J, dq, p, ref, w_e, out)
    phi = out[rs.phi:rs.x_t]
    if S.size:
        if started:
            _net.update(S, hp, Wc[o.eps:o.Jt])     # eq 22–26
        _net.output(S, hp, out[rs.x_t:rs.f_e])
        P = S.size - m
        for i in range(m):
            phi[i] = S[P + i]
    else:
        phi[:] = 0.0
    return inverse_dynamics(Wc, M, h, J, jdq, dq, w_e, out)
