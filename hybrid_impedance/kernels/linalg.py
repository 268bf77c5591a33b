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

    Args:
        A: (m, n) in; U: (m, m), s: (m,), Vt: (m, n) out.
    """
    m, n = A.shape
    W = A.copy()
    for i in range(m):
        for j in range(m):
            U[i, j] = 1.0 if i == j else 0.0
    for _ in range(60):
        rotated = False
        for a in range(m - 1):
            for b in range(a + 1, m):
                al, be, ga = 0.0, 0.0, 0.0
                for k in range(n):
                    al += W[a, k] * W[a, k]
                    be += W[b, k] * W[b, k]
                    ga += W[a, k] * W[b, k]
                if abs(ga) <= 1e-15 * np.sqrt(al * be) or ga == 0.0:
                    continue
                rotated = True
                zeta = (be - al) / (2.0 * ga)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for k in range(n):
                    wa, wb = W[a, k], W[b, k]
                    W[a, k] = c * wa - sn * wb
                    W[b, k] = sn * wa + c * wb
                for k in range(m):
                    ua, ub = U[k, a], U[k, b]
                    U[k, a] = c * ua - sn * ub
                    U[k, b] = sn * ua + c * ub
        if not rotated:
            break
    norms = np.empty(m)
    for i in range(m):
        acc = 0.0
        for k in range(n):
            acc += W[i, k] * W[i, k]
        norms[i] = np.sqrt(acc)
    U0 = U.copy()
    taken = np.zeros(m, dtype=np.bool_)
    for r in range(m):  # descending order by selection (m ≤ 6)
        i = -1
        for j in range(m):
            if not taken[j] and (i < 0 or norms[j] > norms[i]):
                i = j
        taken[i] = True
        s[r] = norms[i]
        for k in range(m):
            U[k, r] = U0[k, i]
        for k in range(n):
            Vt[r, k] = W[i, k] / norms[i] if norms[i] > 0.0 else 0.0



