"""Kernels of the controller: the outer hybrid impedance law and the inner inverse dynamics.

Eq 10–15 of the paper, with the dynamically consistent, damped task inverse
of :class:`~hybrid_impedance.control.controller.TaskInverse`. Shapes: n joints, m task
axes; J (6, n) the tool Jacobian in world axes at the tool; P (m, 6) the
task's selection of the task-frame twist.

The controller's record of one step (``out``) is :data:`.records.STEP`; its
workspace is two declared records, :data:`CONTROL` (float64: parameters and the
state between steps) and :data:`COUNTS` (int64: sizes, flags, the sample count,
the compensator's kind); the reference row is :data:`.records.REFERENCE`.
"""

from __future__ import annotations

import numpy as np

from . import kernel
from .codes import COMPENSATOR_FAULT, OK, SINGULAR
from .compensators import compensator_step
from .layout import Layout, part
from .linalg import cholesky, cholesky_solve, row_svd_into
from .memory import array_at, int_array_at
from .passivity import L_HAS_GUARD, L_HAS_TANK, layers_compiled
from .records import INPUT, INPUT_F, REFERENCE, REFERENCE_F, STEP, STEP_F

#: The control step's scratch, written before it is read in every step (no kernel of the
#: step allocates: an allocation inside numba costs about as much as the 2-DOF task
#: inverse's arithmetic): the factors L_M (n × n), M̂⁻¹ J_tᵀ (n × m), L_A (m × m) and A
#: (m × m) of :func:`task_inverse`, the Jacobi SVD's U (m × m), s (m), Vt, W (m × n each),
#: row norms (m) and U0 (m × m); y (n), eq 15's right-hand side F (m), τ_0 (n), b (m), the
#: compensator's torque τ_c (n) and the finite difference of ẋ (m).
SCRATCH = Layout("scratch", ("LM", "n*n"), ("MJt", "n*m"), ("LA", "m*m"), ("A", "m*m"),
                 ("U", "m*m"), ("s", "m"), ("Vt", "n*m"), ("W", "n*m"), ("norms", "m"),
                 ("U0", "m*m"), ("y", "n"), ("F", "m"), ("tau0", "n"), ("b", "m"),
                 ("tau_c", "n"), ("acc", "m"))
SCRATCH_SPEC, SCRATCH_F = SCRATCH.spec, SCRATCH.fields

#: The controller's float64 workspace: the period dt (s), the singularity threshold σ and
#: damping λ_max; P (m × 6), G (6 × m: [1/M_d, F, M_d I, B_d I, K_d I, B_d]), p_task (3);
#: the posture impedance K_ns, B_ns and q_posture ⊖ q (n each); the state x_t, ẋ_t,
#: ẍ_t(prev), ẋ(prev), ε (m each); the compensators' input record (:data:`.records.INPUT`,
#: J_t inside it); the rotations' logs ``rot`` = [log(R_taskᵀ R); log(R_ref Rᵀ)] (6,
#: written by Python, Pinocchio's log3, on a task with rotational axes), R_task (3 × 3) and
#: the step's scratch (:data:`SCRATCH`).
CONTROL = Layout("control", ("dt", 1), ("sigma", 1), ("lambda_max", 1), ("P", "6*m"),
                 ("G", "6*m"), ("p_task", 3), ("K_ns", "n"), ("B_ns", "n"), ("dq_ns", "n"),
                 ("x_t", "m"), ("dx_t", "m"), ("xdd_prev", "m"), ("dx_prev", "m"),
                 ("eps", "m"), ("input", INPUT), ("rot", 6), ("R_task", 9),
                 ("scratch", SCRATCH))
CONTROL_SPEC, CONTROL_F = CONTROL.spec, CONTROL.fields

#: The controller's int64 header: joints n, task axes m, 1 with a posture impedance, 1 when
#: the kernel estimates ẍ of ε itself (the finite difference of the measured ẋ, eq 21; 0:
#: a Python estimator writes ε), the samples stepped so far, the compensator's kind
#: (:mod:`.compensators`).
COUNTS = Layout("counts", ("n", 1), ("m", 1), ("nullspace", 1), ("estimate", 1),
                ("sample", 1), ("kind", 1),
                # the run's offsets of the records below, written once (Python: fill_offsets)
                ("step_offsets", len(STEP.names) + 1), ("control_offsets", len(CONTROL.names) + 1),
                ("input_offsets", len(INPUT.names) + 1),
                ("reference_offsets", len(REFERENCE.names) + 1),
                ("scratch_offsets", len(SCRATCH.names) + 1))
COUNTS_F = COUNTS.fields
_CO = COUNTS.slices()
#: Where the header keeps each record's offsets (constants of the declaration).
STEP_AT, STEP_TO = _CO["step_offsets"].start, _CO["step_offsets"].stop
CONTROL_AT, CONTROL_TO = _CO["control_offsets"].start, _CO["control_offsets"].stop
INPUT_AT, INPUT_TO = _CO["input_offsets"].start, _CO["input_offsets"].stop
REFERENCE_AT, REFERENCE_TO = _CO["reference_offsets"].start, _CO["reference_offsets"].stop
SCRATCH_AT, SCRATCH_TO = _CO["scratch_offsets"].start, _CO["scratch_offsets"].stop

#: The addresses (then the sizes) of a controller's arrays for :func:`control_step_at`:
#: its workspace, its header, the compensator's state, parameters and terms, the passivity
#: layers' workspace and their log (:mod:`.passivity`); then, for :func:`control_step_live`,
#: the controller's model's live views of Pinocchio's data: M̂ (column-major storage), ĥ
#: and the tool position.
(A_CONTROL, A_COUNTS, A_STATE, A_PARAMS, A_AUX, A_LAYERS, A_LAYER_LOG, A_MASS, A_BIAS,
 A_TOOL) = range(10)
A_ARRAYS = 10


def fill_offsets(Ic: np.ndarray, n: int, m: int) -> None:
    """Write the records' offsets for n joints and m task axes into the header Ic."""
    Ic[STEP_AT:STEP_TO] = STEP.offsets(n, m)
    Ic[CONTROL_AT:CONTROL_TO] = CONTROL.offsets(n, m)
    Ic[INPUT_AT:INPUT_TO] = INPUT.offsets(n, m)
    Ic[REFERENCE_AT:REFERENCE_TO] = REFERENCE.offsets(n, m)
    Ic[SCRATCH_AT:SCRATCH_TO] = SCRATCH.offsets(n, m)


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
    threshold, c_i = v_iᵀ M⁻¹ v_i), Λ̂ = A⁻¹ kept as its Cholesky factor
    (:func:`task_inverse_into` on scratch of its own).

    Args:
        LM: (n, n) out, Cholesky factor of M; MJt: (n, m) out, M⁻¹ J_tᵀ;
        LA: (m, m) out, Cholesky factor of A.

    Returns:
        (σ_min of J_t, λ² of its direction, True unless A is singular).
    """
    m, n = Jt.shape
    return task_inverse_into(Jt, M, threshold, max_damping, LM, MJt, LA, np.empty((m, m)),
                             np.empty((m, m)), np.empty(m), np.empty((m, n)),
                             np.empty((m, n)), np.empty(m), np.empty((m, m)), np.empty(n))


@kernel
def task_inverse_into(Jt, M, threshold, max_damping, LM, MJt, LA, A, U, s, Vt, W, norms, U0,
                      y):  # pragma: no cover - compiled
    """:func:`task_inverse` on the caller's scratch (:data:`SCRATCH`'s fields).

    The SVD's vectors are computed only when a direction is damped (λ² > 0):
    its singular values are the same bits either way (:func:`.linalg.row_svd_into`).

    Args:
        A, U: (m, m); s: (m,); Vt, W: (m, n); norms: (m,); U0: (m, m); y: (n,): scratch.
    """
    m, n = Jt.shape
    if not cholesky(M, LM):
        return 0.0, 0.0, False
    for j in range(m):
        cholesky_solve(LM, Jt[j], MJt[:, j])  # (reads Jt[j], writes only the column)
    row_svd_into(Jt, U, s, Vt, W, norms, U0, False)
    sigma = s[m - 1]
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for p in range(n):
                acc += Jt[i, p] * MJt[p, j]
            A[i, j] = acc
    lam2 = lambda2(sigma, threshold, max_damping)
    if lam2 > 0.0:  # rare: damp the directions below the threshold
        row_svd_into(Jt, U, s, Vt, W, norms, U0, True)
        for i in range(m):
            if s[i] < threshold:
                cholesky_solve(LM, Vt[i], y)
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
        out[i] = _row(P, i, lin[0], lin[1], lin[2], ang[0], ang[1], ang[2])


@kernel
def _row(P, i, l0, l1, l2, a0, a1, a2):  # pragma: no cover - compiled
    """Row i of P times the 6-vector [l; a] (summed in the order of :func:`task_rows`)."""
    a = 0.0
    a += P[i, 0] * l0
    a += P[i, 1] * l1
    a += P[i, 2] * l2
    a += P[i, 3] * a0
    a += P[i, 4] * a1
    a += P[i, 5] * a2
    return a


@kernel
def task_coordinates(P, p_task, R_task, p, rot, x):  # pragma: no cover - compiled
    """Task coordinates x (m,): P_lin (p − p_task) + P_rot R_task rot, rot = log(R_taskᵀ R)."""
    d0, d1, d2 = p[0] - p_task[0], p[1] - p_task[1], p[2] - p_task[2]
    w0 = R_task[0, 0] * rot[0] + R_task[0, 1] * rot[1] + R_task[0, 2] * rot[2]
    w1 = R_task[1, 0] * rot[0] + R_task[1, 1] * rot[1] + R_task[1, 2] * rot[2]
    w2 = R_task[2, 0] * rot[0] + R_task[2, 1] * rot[1] + R_task[2, 2] * rot[2]
    for i in range(P.shape[0]):  # task_rows on scalars (no temporaries: the hot path)
        x[i] = _row(P, i, d0, d1, d2, w0, w1, w2)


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
    d0, d1, d2 = p_ref[0] - p[0], p_ref[1] - p[1], p_ref[2] - p[2]
    for i in range(P.shape[0]):
        e[i] = _row(P, i, d0, d1, d2, rot[0], rot[1], rot[2])


@kernel
def finite_difference(v, v_prev, dt, a):  # pragma: no cover - compiled
    """A = (v − v_prev) / dt, the mean acceleration over the interval (eq 21's ẍ)."""
    for i in range(v.size):
        a[i] = (v[i] - v_prev[i]) / dt


@kernel
def outer_law(Wc, Ic, J, dq, p, ref, w_e, out):  # pragma: no cover - compiled
    """Task signals and the outer law's target acceleration ẍ_t (eq 11, 13, 14).

    eq 11 on force rows, M_d ẍ + B_d ẋ = f_d − f_e, and eq 13 on impedance rows,
    ẍ_d + M_d⁻¹ (B_d ė + K_d e), as one masked expression:
    M_d ẍ_t = −B_d ẋ + F (f_d − f_e) + I (M_d ẍ_d + B_d ẋ_d + K_d e), with F, I
    the 0/1 masks of the two subspaces. From the second step on, ε of the
    interval just ended (eq 18, 20, 21) when the kernel estimates the
    acceleration, and x_t advanced by the double integral of the last ẍ_t.

    Args:
        Wc, Ic: the controller's workspace and header (J_t written, state advanced).
        J, dq: (6, n) Jacobian and (n,) joint velocity; p: (3,) tool position, m.
        ref: the reference row (:data:`.records.REFERENCE`); w_e: (6,) the measured wrench.
        out: the step's record (:data:`.records.STEP`); x … ẍ_t, x_t, f_e, ε written.
    """
    n, m = Ic[COUNTS_F.n], Ic[COUNTS_F.m]
    o, rs, rr = Ic[CONTROL_AT:CONTROL_TO], Ic[STEP_AT:STEP_TO], Ic[REFERENCE_AT:REFERENCE_TO]
    ci = part(Wc, o, CONTROL_F.input)
    P = part(Wc, o, CONTROL_F.P).reshape((m, 6))
    G = part(Wc, o, CONTROL_F.G).reshape((6, m))
    Jt = part(ci, Ic[INPUT_AT:INPUT_TO], INPUT_F.Jt).reshape((m, n))
    rot = part(Wc, o, CONTROL_F.rot)
    dt = Wc[o[CONTROL_F.dt]]
    x, dx, e = part(out, rs, STEP_F.x), part(out, rs, STEP_F.dx), part(out, rs, STEP_F.e)
    de, xdd = part(out, rs, STEP_F.de), part(out, rs, STEP_F.xdd_t)
    x_t, f_e, eps_out = part(out, rs, STEP_F.x_t), part(out, rs, STEP_F.f_e), \
        part(out, rs, STEP_F.eps)
    v_ref, a_ref = part(ref, rr, REFERENCE_F.v_ref), part(ref, rr, REFERENCE_F.a_ref)
    f_d = part(ref, rr, REFERENCE_F.f_d)
    for i in range(m):
        for j in range(n):
            acc = 0.0
            for r in range(6):
                acc += P[i, r] * J[r, j]
            Jt[i, j] = acc
    task_coordinates(P, part(Wc, o, CONTROL_F.p_task),
                     part(Wc, o, CONTROL_F.R_task).reshape((3, 3)), p, rot[:3], x)
    task_error(P, part(ref, rr, REFERENCE_F.p_ref), p, rot[3:], e)
    for i in range(m):
        v = 0.0
        for j in range(n):
            v += Jt[i, j] * dq[j]
        dx[i] = v
        vt, at, fe = 0.0, 0.0, 0.0
        for r in range(6):
            vt += P[i, r] * v_ref[r]
            at += P[i, r] * a_ref[r]
            fe += P[i, r] * w_e[r]
        de[i], f_e[i] = vt - v, fe
        # eq 11 (force rows) and eq 13 (impedance rows), in the task order of eq 14
        xdd[i] = G[0, i] * (G[1, i] * (f_d[i] - fe) + G[2, i] * at + G[3, i] * vt
                            + G[4, i] * e[i] - G[5, i] * v)
    xt, dxt = part(Wc, o, CONTROL_F.x_t), part(Wc, o, CONTROL_F.dx_t)
    xdd_prev, dx_prev = part(Wc, o, CONTROL_F.xdd_prev), part(Wc, o, CONTROL_F.dx_prev)
    eps = part(Wc, o, CONTROL_F.eps)
    if Ic[COUNTS_F.sample] > 0:
        if Ic[COUNTS_F.estimate] == 1:  # ε = ẍ_t(prev) − (ẋ − ẋ_prev)/dt (eq 18, 21)
            a = part(part(Wc, o, CONTROL_F.scratch), Ic[SCRATCH_AT:SCRATCH_TO],
                     SCRATCH_F.acc)
            finite_difference(dx, dx_prev, dt, a)
            for i in range(m):
                eps[i] = xdd_prev[i] - a[i]
        for i in range(m):
            # x_t: double integral of ẍ_t over the interval just ended
            xt[i] = xt[i] + dt * dxt[i] + 0.5 * (dt * dt) * xdd_prev[i]
            dxt[i] = dxt[i] + dt * xdd_prev[i]
    for i in range(m):
        dx_prev[i] = dx[i]
        x_t[i] = xt[i]
        eps_out[i] = eps[i]  # the interval's ε in the record (a Python estimator's ε
        # replaces it: HybridImpedanceController.step_into)


@kernel
def compensator_input(Wc, Ic, jdq, ref):  # pragma: no cover - compiled
    """The compensators' input record after the outer law: J̇_t q̇ = P J̇q̇ and f_d (m each).

    Args:
        Wc, Ic: the controller's workspace (J_t and τ_prev already in its input record).
        jdq: (6,) J̇q̇; ref: the reference row.

    Returns:
        The input record (:data:`.records.INPUT`), a view into Wc.
    """
    m = Ic[COUNTS_F.m]
    o = Ic[CONTROL_AT:CONTROL_TO]
    ci = part(Wc, o, CONTROL_F.input)
    oi = Ic[INPUT_AT:INPUT_TO]
    P = part(Wc, o, CONTROL_F.P).reshape((m, 6))
    jdq_t, f_d = part(ci, oi, INPUT_F.jdq_t), part(ci, oi, INPUT_F.f_d)
    f_ref = part(ref, Ic[REFERENCE_AT:REFERENCE_TO], REFERENCE_F.f_d)
    for i in range(m):
        a = 0.0
        for r in range(6):
            a += P[i, r] * jdq[r]
        jdq_t[i] = a
        f_d[i] = f_ref[i]
    return ci


@kernel
def inverse_dynamics(Wc, Ic, M, h, J, jdq, dq, w_e, out):  # pragma: no cover - compiled
    """Eq 15 in joint space with the damped, dynamically consistent inverse.

    τ = J_tᵀ Λ̂ (ẍ_t + Φ − P J̇q̇) + ĥ + Jᵀ w_e + N̂ᵀ τ_0, N̂ᵀ τ_0 = τ_0 − J_tᵀ Λ̂ J_t M̂⁻¹ τ_0,
    τ_0 = K (q_posture ⊖ q) − B q̇ on redundant arms with a posture (zero otherwise).

    Args:
        Wc, Ic: the controller's workspace (J_t from :func:`outer_law`; ẍ_t(prev) ← ẍ_t).
        M: (n, n) M̂ (its upper triangle is read); h: (n,) ĥ; J: (6, n); jdq: (6,)
            J̇q̇; dq: (n,); w_e: (6,).
        out: the step's record; τ, σ_min, λ² written, ẍ_t and Φ read.

    Returns:
        False when the task Jacobian is singular and the damping is off.
    """
    n, m = Ic[COUNTS_F.n], Ic[COUNTS_F.m]
    o, rs = Ic[CONTROL_AT:CONTROL_TO], Ic[STEP_AT:STEP_TO]
    P = part(Wc, o, CONTROL_F.P).reshape((m, 6))
    Jt = part(part(Wc, o, CONTROL_F.input), Ic[INPUT_AT:INPUT_TO],
              INPUT_F.Jt).reshape((m, n))
    sc, osc = part(Wc, o, CONTROL_F.scratch), Ic[SCRATCH_AT:SCRATCH_TO]
    LM, MJt = part(sc, osc, SCRATCH_F.LM).reshape((n, n)), \
        part(sc, osc, SCRATCH_F.MJt).reshape((n, m))
    LA = part(sc, osc, SCRATCH_F.LA).reshape((m, m))
    sigma, lam2, ok = task_inverse_into(
        Jt, M, Wc[o[CONTROL_F.sigma]], Wc[o[CONTROL_F.lambda_max]], LM, MJt, LA,
        part(sc, osc, SCRATCH_F.A).reshape((m, m)), part(sc, osc, SCRATCH_F.U).reshape((m, m)),
        part(sc, osc, SCRATCH_F.s), part(sc, osc, SCRATCH_F.Vt).reshape((m, n)),
        part(sc, osc, SCRATCH_F.W).reshape((m, n)), part(sc, osc, SCRATCH_F.norms),
        part(sc, osc, SCRATCH_F.U0).reshape((m, m)), part(sc, osc, SCRATCH_F.y))
    out[rs[STEP_F.sigma_min]] = sigma
    out[rs[STEP_F.damping]] = lam2
    if not ok:
        return False
    xdd, phi = part(out, rs, STEP_F.xdd_t), part(out, rs, STEP_F.phi)
    xdd_prev = part(Wc, o, CONTROL_F.xdd_prev)
    F = part(sc, osc, SCRATCH_F.F)
    for i in range(m):
        a = 0.0
        for r in range(6):
            a += P[i, r] * jdq[r]
        F[i] = xdd[i] + phi[i] - a
        xdd_prev[i] = xdd[i]
    cholesky_solve(LA, F, F)
    tau = part(out, rs, STEP_F.tau)
    for j in range(n):
        t = 0.0
        for i in range(m):
            t += Jt[i, j] * F[i]
        w = 0.0
        for r in range(6):
            w += J[r, j] * w_e[r]
        tau[j] = t + h[j] + w                     # eq 15 in joint space
    if Ic[COUNTS_F.nullspace] != 0:
        Kn, Bn = part(Wc, o, CONTROL_F.K_ns), part(Wc, o, CONTROL_F.B_ns)
        dqn = part(Wc, o, CONTROL_F.dq_ns)
        tau0 = part(sc, osc, SCRATCH_F.tau0)
        for j in range(n):
            tau0[j] = Kn[j] * dqn[j] - Bn[j] * dq[j]
        b = part(sc, osc, SCRATCH_F.b)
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
def compiled_code(code, phi, tau_c):  # pragma: no cover - compiled
    """A compiled compensator's code: its own, or COMPENSATOR_FAULT for a non-finite output.

    Args:
        code: what its kernel returned (0: OK); phi: (m,) its Φ; tau_c: (n,) its torque.
    """
    bad = code != 0
    for v in phi:
        bad = bad or not np.isfinite(v)
    for v in tau_c:
        bad = bad or not np.isfinite(v)
    return COMPENSATOR_FAULT if bad else OK


@kernel
def apply_compensation(Wc, Ic, M, h, J, jdq, dq, w_e, code, tau_c, out):  # pragma: no cover
    """The compensator's Φ (in ``out``) and torque τ_c into the command, and the step's end.

    A nonzero code is the compensator's fault (:func:`compiled_code` for a
    compiled one); else :func:`inverse_dynamics` (Φ joins ẍ_t, eq 15), τ += τ_c,
    τ_prev ← τ (the compensators' input record) and the sample count advances. (A
    Python compensator's non-finite output reaches the torque check, a
    ``non_finite`` fault, as the command it makes.)

    Args:
        Wc, Ic: the controller's workspace and header.
        M, h, J, jdq, dq, w_e: as in :func:`inverse_dynamics`.
        code: the compensator's code (0: OK); tau_c: (n,) its torque, N·m.
        out: the step's record (Φ written by the compensator).

    Returns:
        OK, SINGULAR (the task Jacobian singular, the damping off) or COMPENSATOR_FAULT.
    """
    n = Ic[COUNTS_F.n]
    rs = Ic[STEP_AT:STEP_TO]
    Ic[COUNTS_F.sample] += 1
    if code != 0:
        return COMPENSATOR_FAULT
    # (an energy tank that scales Φ or ẍ_t acts here, before eq 15 reads them)
    if not inverse_dynamics(Wc, Ic, M, h, J, jdq, dq, w_e, out):
        return SINGULAR
    tau = part(out, rs, STEP_F.tau)
    tau_prev = part(part(Wc, Ic[CONTROL_AT:CONTROL_TO], CONTROL_F.input),
                    Ic[INPUT_AT:INPUT_TO], INPUT_F.tau_prev)
    for j in range(n):
        tau[j] += tau_c[j]
        tau_prev[j] = tau[j]
    return OK


@kernel
def control_step(Wc, Ic, S, hp, aux, Wl, Llog, q, J, jdq, M, h, p, dq, ref, w_e,
                 out):  # pragma: no cover - compiled
    """A whole control step with a built-in compiled compensator, in one call.

    :func:`outer_law` (eq 11–14, ε); the compensator of kind ``Ic[kind]``
    (:func:`~.compensators.compensator_step`: Φ and τ_c from its state S,
    parameters hp and per-sample terms aux); the passivity layers, when on
    (:func:`~.passivity.layers_compiled`: ẍ_t's force rows, Φ and τ_c rewritten);
    :func:`apply_compensation` (eq 15).

    Args:
        S, hp, aux: the compensator's compiled state, parameters and terms.
        Wl, Llog: the passivity layers' workspace (:data:`~.passivity.LAYERS`; both
            flags 0: no layer, the step is exactly eq 11–15) and their per-sample log.
        q: (nq,) the measured configuration. The others as in :func:`outer_law` and
            :func:`inverse_dynamics`.

    Returns:
        OK, SINGULAR or COMPENSATOR_FAULT (:mod:`.codes`).
    """
    k = Ic[COUNTS_F.sample]
    outer_law(Wc, Ic, J, dq, p, ref, w_e, out)
    ci = compensator_input(Wc, Ic, jdq, ref)
    phi = part(out, Ic[STEP_AT:STEP_TO], STEP_F.phi)
    phi[:] = 0.0
    oc = Ic[CONTROL_AT:CONTROL_TO]
    tau_c = part(part(Wc, oc, CONTROL_F.scratch), Ic[SCRATCH_AT:SCRATCH_TO], SCRATCH_F.tau_c)
    tau_c[:] = 0.0
    dt = Wc[oc[CONTROL_F.dt]]
    code = compensator_step(Ic[COUNTS_F.kind], S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci,
                            out, phi, tau_c)
    code = compiled_code(code, phi, tau_c)
    if Wl[L_HAS_TANK] != 0.0 or Wl[L_HAS_GUARD] != 0.0:
        # the passivity layers where Φ joins ẍ_t, before eq 15 (as the Python path's
        # HybridImpedanceController._apply_layers, on every sample, a fault's included)
        rs = Ic[STEP_AT:STEP_TO]
        layers_compiled(Wl, Llog, part(out, rs, STEP_F.xdd_t), phi, tau_c,
                        part(out, rs, STEP_F.dx), part(out, rs, STEP_F.de),
                        part(out, rs, STEP_F.e), part(out, rs, STEP_F.f_e),
                        part(ref, Ic[REFERENCE_AT:REFERENCE_TO], REFERENCE_F.f_d), dq)
    return apply_compensation(Wc, Ic, M, h, J, jdq, dq, w_e, code, tau_c, out)


@kernel
def _table_arrays(T):  # pragma: no cover - compiled
    """The controller's arrays at the addresses of T (the ``A_*`` slots up to A_LAYER_LOG)."""
    return (array_at(T[A_CONTROL], T[A_ARRAYS + A_CONTROL]),
            int_array_at(T[A_COUNTS], T[A_ARRAYS + A_COUNTS]),
            array_at(T[A_STATE], T[A_ARRAYS + A_STATE]),
            array_at(T[A_PARAMS], T[A_ARRAYS + A_PARAMS]),
            array_at(T[A_AUX], T[A_ARRAYS + A_AUX]),
            array_at(T[A_LAYERS], T[A_ARRAYS + A_LAYERS]),
            array_at(T[A_LAYER_LOG], T[A_ARRAYS + A_LAYER_LOG]))


@kernel
def control_step_live(T, q, J, jdq, dq, ref, w_e, out):  # pragma: no cover - compiled
    """:func:`control_step_at` with M̂, ĥ and the tool position read from T too.

    They are the controller's model's live views of Pinocchio's ``data``
    (:meth:`~hybrid_impedance.robot.model.RobotModel.live_views`), at addresses fixed for
    the life of ``data``: three array arguments fewer than :func:`control_step_at`
    (numba's dispatch is per argument). M̂'s storage is column-major, hence the transpose.
    """
    Wc, Ic, S, hp, aux, Wl, Llog = _table_arrays(T)
    n = Ic[COUNTS_F.n]
    M = array_at(T[A_MASS], (n, n)).T
    h, p = array_at(T[A_BIAS], n), array_at(T[A_TOOL], 3)
    return control_step(Wc, Ic, S, hp, aux, Wl, Llog, q, J, jdq, M, h, p, dq, ref, w_e, out)


@kernel
def control_step_at(T, q, J, jdq, M, h, p, dq, ref, w_e, out):  # pragma: no cover
    """:func:`control_step` on the controller's arrays at the addresses of T (the ``A_*`` slots).

    The same step with five array arguments fewer: numba's dispatch costs about
    0.2 µs per array argument, a tenth of the 2-DOF step (:mod:`.memory`). The
    caller keeps the arrays alive and unmoved while T is in use.
    """
    Wc, Ic, S, hp, aux, Wl, Llog = _table_arrays(T)
    return control_step(Wc, Ic, S, hp, aux, Wl, Llog, q, J, jdq, M, h, p, dq, ref, w_e, out)
