"""Kernels of the per-cycle checks: the state within its bounds, the torque within its limits."""

from __future__ import annotations

import numpy as np

from . import kernel


@kernel
def state_ok(q, dq, s, q_lower, q_upper, dq_max):  # pragma: no cover - compiled
    """True when q (n,), q̇ (n,) are within their bounds and every value is finite."""
    for i in range(q.size):
        if not (q_lower[i] <= q[i] <= q_upper[i]) or not (abs(dq[i]) <= dq_max[i]):
            return False
    for v in s:
        if not np.isfinite(v):
            return False
    return True


@kernel
def torque_check(tau, tau_ok, tau_sat, saturate, out):  # pragma: no cover - compiled
    """The torque to apply: 0 as commanded, 1 saturated to ±tau_sat, 2 a fault.

    A fault is |τ_i| > tau_ok on some joint, or a non-finite τ. ``out`` (n,)
    gets the torque to apply (the command, or its saturation).
    """
    code = 0
    for i in range(tau.size):
        a = abs(tau[i])
        if not a <= tau_ok[i]:
            return 2
        out[i] = tau[i]
        if saturate and a > tau_sat[i]:
            out[i] = min(max(tau[i], -tau_sat[i]), tau_sat[i])
            code = 1
    return code
