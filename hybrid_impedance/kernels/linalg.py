"""Small dense linear algebra for the kernels: Cholesky and a Jacobi SVD.

The matrices are tiny (m ≤ 6 task axes, n ≤ a dozen joints): loops without
LAPACK's per-call workspace cost less than a LAPACK call, and the Jacobi SVD
has high relative accuracy.
"""

from __future__ import annotations

import numpy as np

from . import kernel


@kernel
def cholesky(A, L):  # pragma: no cover - compiled
    """Lower Cholesky factor L of the symmetric A (k, k), read from its upper triangle.

    Returns:
        False when A is not (numerically) positive definite.
    """
    k = A.shape[0]
    for j in range(k):
        s = A[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, k):
            t = A[j, i]
            for p in range(j):
                t -= L[i, p] * L[j, p]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@kernel
def cholesky_solve(L, b, x):  # pragma: no cover - compiled
    """X = (L Lᵀ)⁻¹ b for b (k,) (forward, then back substitution); x may be b."""
    k = L.shape[0]
    for i in range(k):
        s = b[i]
        for p in range(i):
            s -= L[i, p] * x[p]
        x[i] = s / L[i, i]
    for i in range(k - 1, -1, -1):
        s = x[i]
        for p in range(i + 1, k):
            s -= L[p, i] * x[p]
        x[i] = s / L[i, i]


@kernel
def row_svd(A, U, s, Vt):  # pragma: no cover - compiled
    """Thin SVD A = U diag(s) Vt of A (m, n), m ≤ n, by one-sided Jacobi on its rows.

    Plane rotations orthogonalise the rows of A (accumulated in U); the
    singular values are the final rows' norms, in descending order, and Vt's
    rows their directions (zero rows for zero singular values). Jacobi has high
    relative accuracy, and on these tiny matrices it needs no LAPACK workspace.
    (:func:`row_svd_into` on scratch of its own.)

    Args:
        A: (m, n) in; U: (m, m), s: (m,), Vt: (m, n) out.
    """
    m, n = A.shape
    row_svd_into(A, U, s, Vt, np.empty((m, n)), np.empty(m), np.empty((m, m)), True)


@kernel
def row_svd_into(A, U, s, Vt, W, norms, U0, vectors):  # pragma: no cover - compiled
    """:func:`row_svd` on the caller's scratch, and without U and Vt unless ``vectors``.

    The rotations of the rows (W) do not depend on U, so s is bit for bit the
    same with and without the vectors: a caller that needs only s (the control
    step away from a singularity) skips U's updates and Vt. A row's squared norm
    is kept between pairs until a rotation changes the row (the same sum, in
    the same order, as recomputing it).

    Args:
        A: (m, n) in, m ≤ 6 (… ≤ 62: the rows' cache is one int's bits).
        U: (m, m), s: (m,), Vt: (m, n) out (U and Vt written only with ``vectors``).
        W: (m, n), norms: (m,), U0: (m, m) scratch.
        vectors: False: s only.
    """
    m, n = A.shape
    for i in range(m):
        for k in range(n):
            W[i, k] = A[i, k]
    if vectors:
        for i in range(m):
            for j in range(m):
                U[i, j] = 1.0 if i == j else 0.0
    clean = 0  # bit i: norms[i] holds row i's squared norm (row i not rotated since)
    for _ in range(60):
        rotated = False
        for a in range(m - 1):
            for b in range(a + 1, m):
                if not clean & (1 << a):
                    acc = 0.0
                    for k in range(n):
                        acc += W[a, k] * W[a, k]
                    norms[a] = acc
                    clean |= 1 << a
                if not clean & (1 << b):
                    acc = 0.0
                    for k in range(n):
                        acc += W[b, k] * W[b, k]
                    norms[b] = acc
                    clean |= 1 << b
                al, be, ga = norms[a], norms[b], 0.0
                for k in range(n):
                    ga += W[a, k] * W[b, k]
                if abs(ga) <= 1e-15 * np.sqrt(al * be) or ga == 0.0:
                    continue
                rotated = True
                clean &= ~((1 << a) | (1 << b))
                zeta = (be - al) / (2.0 * ga)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for k in range(n):
                    wa, wb = W[a, k], W[b, k]
                    W[a, k] = c * wa - sn * wb
                    W[b, k] = sn * wa + c * wb
                if vectors:
                    for k in range(m):
                        ua, ub = U[k, a], U[k, b]
                        U[k, a] = c * ua - sn * ub
                        U[k, b] = sn * ua + c * ub
        if not rotated:
            break
    for i in range(m):
        if not clean & (1 << i):
            acc = 0.0
            for k in range(n):
                acc += W[i, k] * W[i, k]
            norms[i] = acc
        norms[i] = np.sqrt(norms[i])
    if vectors:
        for i in range(m):
            for k in range(m):
                U0[i, k] = U[i, k]
    taken = 0  # bit j: column j already placed
    for r in range(m):  # descending order by selection (m ≤ 6)
        i = -1
        for j in range(m):
            if not taken & (1 << j) and (i < 0 or norms[j] > norms[i]):
                i = j
        taken |= 1 << i
        s[r] = norms[i]
        if vectors:
            for k in range(m):
                U[k, r] = U0[k, i]
            for k in range(n):
                Vt[r, k] = W[i, k] / norms[i] if norms[i] > 0.0 else 0.0


@kernel
def symmetric_eigen(A, s, U):  # pragma: no cover - compiled
    """A = U diag(s) Uᵀ for a symmetric A (k, k), by cyclic Jacobi rotations.

    Each rotation J (J_pp = J_qq = c, J_pq = −J_qp = s̃, t = s̃/c the smaller root of
    t² + 2θt − 1 = 0, θ = (A_qq − A_pp)/(2 A_pq)) zeroes A_pq in Jᵀ A J; sweeps repeat
    until the off-diagonal mass is below 10⁻³⁰ of the diagonal's (quadratic
    convergence: a handful of sweeps for k ≤ 12). The eigenvalues come unsorted;
    for a tiny matrix this costs a fraction of a LAPACK call's set-up.

    Args:
        A: (k, k) symmetric (read only); s: (k,) out, the eigenvalues; U: (k, k) out,
            the orthonormal eigenvectors as columns.
    """
    k = A.shape[0]
    B = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            B[i, j] = A[i, j]
            U[i, j] = 1.0 if i == j else 0.0
    for _ in range(60):
        off, diag = 0.0, 0.0
        for i in range(k):
            diag += B[i, i] * B[i, i]
            for j in range(i + 1, k):
                off += B[i, j] * B[i, j]
        if not off > 1e-30 * diag:
            break
        for p in range(k - 1):
            for q in range(p + 1, k):
                apq = B[p, q]
                if apq == 0.0:
                    continue
                theta = (B[q, q] - B[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                sn = t * c
                for r in range(k):
                    brp, brq = B[r, p], B[r, q]
                    B[r, p] = c * brp - sn * brq
                    B[r, q] = sn * brp + c * brq
                for r in range(k):
                    bpr, bqr = B[p, r], B[q, r]
                    B[p, r] = c * bpr - sn * bqr
                    B[q, r] = sn * bpr + c * bqr
                for r in range(k):
                    urp, urq = U[r, p], U[r, q]
                    U[r, p] = c * urp - sn * urq
                    U[r, q] = sn * urp + c * urq
    for i in range(k):
        s[i] = B[i, i]
