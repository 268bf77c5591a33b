"""Kernels of the paper's network (§4.2, eq 16–26) and its bounded learning rules.

The network's whole state lives in one flat vector S, declared as :data:`NETWORK`:

    S = [θ (P) | Δθ (P) | g (P) | θ₀ (P) | X (3m) | A1 (H) | Φ (m)],

θ = [W1 (H × 3m, row-major) | B1 (H) | W2 (m × H) | B2 (m)], P = 3mH + H + mH + m;
g is the last gradient −∂L/∂θ of L = ½‖ε‖², X the tapped delay line
[x_t(t); x_t(t−1); x_t(t−2)], A1 the log-sigmoid layer's output.
Its parameters are hp = [H, m, rule, α, η, σ, ν, R] (the HP_* slots; rule codes:
:data:`RULES`).
"""

from __future__ import annotations

import numpy as np

from . import kernel
from .layout import Layout, field, part
from .layout import offsets as layout_offsets
from .layout import start as layout_start

#: Slots of hp: hidden units H, outputs m, the rule's code, momentum α, rate η, σ of
#: σ-modification, ν of e-modification, radius R of the projection.
HP_H, HP_M, HP_RULE, HP_ALPHA, HP_ETA, HP_SIGMA, HP_NU, HP_RADIUS = range(8)
HP_SIZE = 8

#: Codes of the on-line learning rules in hp[HP_RULE].
RULES = {"backprop": 0.0, "sigma_modification": 1.0, "e_modification": 2.0, "projection": 3.0}


#: θ = [W1 (H × 3m, row-major) | B1 (H) | W2 (m × H, row-major) | B2 (m)].
THETA = Layout("theta", ("W1", "3*h*m"), ("B1", "h"), ("W2", "h*m"), ("B2", "m"))
THETA_SPEC, THETA_F = THETA.spec, THETA.fields

#: The network's state S: θ, its last step Δθ, the last gradient g, the run's initial
#: weights θ₀ (each a :data:`THETA`), the delay line X (3m), the hidden layer A1 (H), Φ (m).
NETWORK = Layout("network", ("theta", THETA), ("dtheta", THETA), ("grad", THETA),
                 ("theta0", THETA), ("X", "3*m"), ("A1", "h"), ("phi", "m"))
NETWORK_SPEC, NETWORK_F = NETWORK.spec, NETWORK.fields


def layout(m: int, H: int) -> dict[str, slice]:
    """The slices of S by field name (:data:`NETWORK`: ``theta`` … ``phi``)."""
    return NETWORK.slices(m=m, h=H)


@kernel
def offsets(H, m):  # pragma: no cover - compiled
    """(inputs 3m, start of B1, of W2, of B2, P) in θ for H hidden units and m outputs."""
    b2 = layout_start(THETA_SPEC, THETA_F.B2, 0, m, 0, H)
    return (3 * m, layout_start(THETA_SPEC, THETA_F.B1, 0, m, 0, H),
            layout_start(THETA_SPEC, THETA_F.W2, 0, m, 0, H), b2, b2 + m)


@kernel
def forward(theta, H, m, X, A1, phi):  # pragma: no cover - compiled
    """A1 = logsig(W1 X + B1), Φ = W2 A1 + B2 (Figure 4) for one input X (3m,)."""
    n_in, b1, w2, b2, _ = offsets(H, m)
    for j in range(H):
        z = 0.0
        for k in range(n_in):
            z += theta[j * n_in + k] * X[k]
        A1[j] = 1.0 / (1.0 + np.exp(-(z + theta[b1 + j])))   # log-sigmoid
    for i in range(m):
        o = 0.0
        for j in range(H):
            o += theta[w2 + i * H + j] * A1[j]
        phi[i] = o + theta[b2 + i]


@kernel
def update(S, hp, eps):  # pragma: no cover - compiled
    """One on-line step on ε (m,) for the last output's X and A1 (eq 22–26, S1–S3).

    The gradient g = −∂L/∂θ (eq 22–26, with W2 before this step), then the rule
    of hp[HP_RULE]: backprop Δθ ← α Δθ + (1 − α) η g, θ ← θ + Δθ (eq 22–25); σ- and
    e-modification subtract σ (θ − θ₀), ν ‖ε‖ (θ − θ₀) from g (eq S1, S2);
    projection keeps ‖θ − θ₀‖ ≤ R with Δθ the step taken (eq S3).
    """
    H, m = int(hp[HP_H]), int(hp[HP_M])
    rule, alpha, eta = hp[HP_RULE], hp[HP_ALPHA], hp[HP_ETA]
    n_in, b1, w2, b2, P = offsets(H, m)
    theta = field(S, NETWORK_SPEC, NETWORK_F.theta, 0, m, 0, H)
    dtheta = field(S, NETWORK_SPEC, NETWORK_F.dtheta, 0, m, 0, H)
    g = field(S, NETWORK_SPEC, NETWORK_F.grad, 0, m, 0, H)
    theta0 = field(S, NETWORK_SPEC, NETWORK_F.theta0, 0, m, 0, H)
    X = field(S, NETWORK_SPEC, NETWORK_F.X, 0, m, 0, H)
    A1 = field(S, NETWORK_SPEC, NETWORK_F.A1, 0, m, 0, H)
    for j in range(H):
        back = 0.0
        for i in range(m):
            back += theta[w2 + i * H + j] * eps[i]
        d1 = A1[j] * (1.0 - A1[j]) * back                   # eq 26
        for k in range(n_in):
            g[j * n_in + k] = d1 * X[k]                      # D1 Xᵀ (eq 22)
        g[b1 + j] = d1                                       # eq 23
    for i in range(m):
        for j in range(H):
            g[w2 + i * H + j] = eps[i] * A1[j]               # ε A1ᵀ (eq 24)
        g[b2 + i] = eps[i]                                   # eq 25
    c = (1.0 - alpha) * eta
    if rule == 0.0:                                          # eq 22–25 at once
        for p in range(P):
            dtheta[p] = alpha * dtheta[p] + c * g[p]
            theta[p] += dtheta[p]
        return
    if rule == 1.0 or rule == 2.0:                           # eq S1, S2
        lam = hp[HP_SIGMA]
        if rule == 2.0:
            lam = hp[HP_NU] * np.sqrt(np.sum(eps * eps))
        for p in range(P):
            g[p] -= lam * (theta[p] - theta0[p])
    for p in range(P):
        dtheta[p] = alpha * dtheta[p] + c * g[p]
    if rule != 3.0:
        for p in range(P):
            theta[p] += dtheta[p]
        return
    r2 = 0.0                                                 # eq S3
    for p in range(P):
        t = theta[p] - theta0[p] + dtheta[p]
        r2 += t * t
    r = np.sqrt(r2)
    scale = hp[HP_RADIUS] / r if r > hp[HP_RADIUS] else 1.0
    for p in range(P):
        dev = theta[p] - theta0[p]
        new = (dev + dtheta[p]) * scale
        dtheta[p] = new - dev
        theta[p] = theta0[p] + new


@kernel
def output(S, hp, x_t):  # pragma: no cover - compiled
    """Shift x_t (m,) into the delay line and run the network: Φ in S's phi (§4.2)."""
    H, m = int(hp[HP_H]), int(hp[HP_M])
    X = field(S, NETWORK_SPEC, NETWORK_F.X, 0, m, 0, H)
    for i in range(m):  # t−1 -> t−2, t -> t−1, then the new x_t
        X[2 * m + i] = X[m + i]
        X[m + i] = X[i]
        X[i] = x_t[i]
    forward(field(S, NETWORK_SPEC, NETWORK_F.theta, 0, m, 0, H), H, m, X,
            field(S, NETWORK_SPEC, NETWORK_F.A1, 0, m, 0, H),
            field(S, NETWORK_SPEC, NETWORK_F.phi, 0, m, 0, H))


@kernel
def batch_forward(theta, H, m, X, A1, phi):  # pragma: no cover - compiled
    """:func:`forward` on every row of X (N, 3m) into A1 (N, H) and Φ (N, m)."""
    for r in range(X.shape[0]):
        forward(theta, H, m, X[r], A1[r], phi[r])


@kernel
def fit(S, hp, X, target, order, losses):  # pragma: no cover - compiled
    """Off-line pattern learning with the paper's rule (eq 22–26) over recorded samples.

    Args:
        S, hp: the network (hp's rule is ignored: backprop); Δθ is zeroed before and after.
        X: (N, 3m) inputs; target: (N, m) what Φ should output.
        order: (epochs, N) the samples' order in each epoch.
        losses: (epochs,) out, ½ mean ‖target − Φ‖² before each epoch.
    """
    H, m = int(hp[HP_H]), int(hp[HP_M])
    o = layout_offsets(NETWORK_SPEC, 0, m, 0, H)
    theta, dtheta = part(S, o, NETWORK_F.theta), part(S, o, NETWORK_F.dtheta)
    Xs, A1 = part(S, o, NETWORK_F.X), part(S, o, NETWORK_F.A1)
    phi = np.empty(m)
    eps = np.empty(m)
    paper = hp.copy()
    paper[HP_RULE] = 0.0
    dtheta[:] = 0.0
    N = X.shape[0]
    for e in range(order.shape[0]):
        total = 0.0
        for r in range(N):
            forward(theta, H, m, X[r], A1, phi)
            for i in range(m):
                d = target[r, i] - phi[i]
                total += d * d
        losses[e] = 0.5 * total / N
        for r in order[e]:
            Xs[:] = X[r]
            forward(theta, H, m, Xs, A1, phi)
            for i in range(m):
                eps[i] = target[r, i] - phi[i]
            update(S, paper, eps)
    dtheta[:] = 0.0
