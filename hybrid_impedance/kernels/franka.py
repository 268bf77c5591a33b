"""Kernels of the Franka plant's cycle: what it computes between readOnce and writeOnce.

Two fused kernels, one per half of the cycle, on workspaces declared below:

- :func:`sense_step` (after ``readOnce``): the generalized-momentum observer's
  update (:func:`.observers.momentum_step`, the same kernel the
  ``momentum_observer`` compensator runs, with no measured wrench to take out
  and τ_J as the torque of the interval), the tare, the wrench
  F = (Jᵀ)⁺ r through a Jacobi SVD of the tool Jacobian (:func:`.linalg.row_svd`;
  numpy's ``pinv`` cutoff: singular values ≤ rcond·σ_max dropped), its normal
  component and the safety envelope's checks (contact-force ceiling, workspace
  box, approach speed before the first contact);
- :func:`command_step` (before ``writeOnce``): τ − g, the hold's joint PD, the
  hand-over blend, libfranka's ``lowpassFilter`` and ``limitRate``
  (:mod:`hybrid_impedance.plants.franka_shaping` writes them out with their
  sources) and the checks of the command and the state against Franka's limits.

Their Python references are the plant's own Python path (``plant.franka.cycle:
python``: :class:`~hybrid_impedance.robot.momentum.MomentumObserver`,
``numpy.linalg.pinv``, :class:`~hybrid_impedance.plants.franka_shaping.TorqueShaper`),
which ``tests/test_franka_cycle.py`` runs beside these on the same replayed
states. The kernels return a code; a nonzero one names the check that failed,
and the plant builds its message (and stops the arm) in Python.
"""

from __future__ import annotations

import numpy as np

from . import kernel
from .layout import Layout, offsets, part
from .linalg import row_svd
from .observers import TERMS, TERMS_F, TERMS_SPEC, momentum_step
from .records import INPUT, INPUT_F, INPUT_SPEC

__all__ = ["COMMAND", "COMMAND_PARAMS", "SENSE", "SENSE_PARAMS", "command_step", "sense_step"]

#: :func:`sense_step`'s codes: the envelope held; the contact-force ceiling, the workspace
#: box (its axis in ``SENSE.axis``), the approach speed crossed.
ENVELOPE_OK, CONTACT_FORCE, WORKSPACE, APPROACH_SPEED = 0, 1, 2, 3
#: :func:`command_step`'s codes: within the limits; a non-finite command or state, the
#: torque, velocity, position limit crossed (the joint in ``COMMAND.joint``).
LIMITS_OK, NON_FINITE, TORQUE_LIMIT, VELOCITY_LIMIT, POSITION_LIMIT = 0, 1, 2, 3, 4

#: The sense half's constants: the surface's outward normal (3; world), whether there is
#: one (1.0) or not (0.0: the force's magnitude is the normal force), the workspace box
#: (3 + 3, world m; ±inf: none), the contact threshold, the force ceiling (N), the
#: approach-speed bound (m/s; inf: none) and the pseudo-inverse's rcond.
SENSE_PARAMS = Layout("franka_sense_params", ("normal", 3), ("has_normal", 1),
                      ("box_min", 3), ("box_max", 3), ("contact_threshold", 1),
                      ("max_contact_force", 1), ("approach_speed", 1), ("rcond", 1))
SENSE_PARAMS_SPEC, SENSE_PARAMS_F = SENSE_PARAMS.spec, SENSE_PARAMS.fields

#: The sense half's workspace: the observer's input record (:data:`.records.INPUT` with
#: m = 0: τ_J as τ_prev), its terms (:data:`.observers.TERMS`: Ĉ, ĝ), M̂ made symmetric
#: (n × n), the tare r_0 (n), a zero wrench (6); out: the tared residual r (n, N·m), the
#: wrench of the tool on the surface w (6, world axes at the tool), its normal force f_n
#: (N), the contact force f_c (|f|, N, when f_n is over the contact threshold, else 0),
#: the approach speed v (m/s, towards the surface), whether the tool touched the
#: surface yet (1.0) and the box axis a ``WORKSPACE`` code names.
SENSE = Layout("franka_sense", ("ci", INPUT), ("terms", TERMS), ("M", "n*n"),
               ("tare", "n"), ("w_zero", 6), ("r", "n"), ("w", 6), ("f_n", 1), ("f_c", 1),
               ("v", 1), ("touched", 1), ("axis", 1))
SENSE_SPEC, SENSE_F = SENSE.spec, SENSE.fields

#: The command half's constants: Franka's limits (torque, velocity, position low and
#: high; n each, after the options' margins), libfranka's rate limit (n, N·m/s), the
#: hold's joint PD (n + n), then whether the rate limit is on (1.0), the low-pass cutoff
#: (Hz; 0: no filter) and the hand-over's duration (s).
COMMAND_PARAMS = Layout("franka_command_params", ("tau_max", "n"), ("dq_max", "n"),
                        ("q_lo", "n"), ("q_hi", "n"), ("rate_max", "n"), ("kp", "n"),
                        ("kd", "n"), ("rate_limit", 1), ("cutoff", 1), ("handover", 1))
COMMAND_PARAMS_SPEC, COMMAND_PARAMS_F = COMMAND_PARAMS.spec, COMMAND_PARAMS.fields

#: The command half's outputs: τ − g (n), the command sent (n), whether the rate limit
#: changed it (1.0), the joint a limit code names.
COMMAND = Layout("franka_command", ("cmd", "n"), ("sent", "n"), ("limited", 1), ("joint", 1))
COMMAND_SPEC, COMMAND_F = COMMAND.spec, COMMAND.fields

_LOWPASS_OFF = 1000.0  # Hz: libfranka's kMaxCutoffFrequency, at or above which it is off


@kernel
def sense_step(S, hp, k, dt, q, dq, tau_J, M_upper, C, g, J, p, ws,
               params):  # pragma: no cover - compiled
    """The observer, the tare, the wrench and the envelope of one sample (the module's docstring).

    Args:
        S, hp: the observer's state (:data:`.observers.MOMENTUM`) and decay
            (:data:`.observers.MOMENTUM_PARAMS`); k: the observer's sample (0: it starts).
        dt: s. q, dq, tau_J: (n,) the robot's state, rad, rad/s, N·m.
        M_upper: (n, n) M̂(q) with its upper triangle filled (Pinocchio's ``crba``).
        C: (n, n) Ĉ(q, q̇); g: (n,) ĝ(q), N·m; J: (6, n) the tool Jacobian
            (LOCAL_WORLD_ALIGNED); p: (3,) the tool position, world m.
        ws: :data:`SENSE`, params: :data:`SENSE_PARAMS`.

    Returns:
        A code of this module (``ENVELOPE_OK`` … ``APPROACH_SPEED``).
    """
    n = dq.size
    o = offsets(SENSE_SPEC, n, 0)
    op = offsets(SENSE_PARAMS_SPEC, 0, 0)
    ci, aux = part(ws, o, SENSE_F.ci), part(ws, o, SENSE_F.terms)
    Mf = part(ws, o, SENSE_F.M).reshape((n, n))
    ot = offsets(TERMS_SPEC, n, 0)
    Ca, ga = part(aux, ot, TERMS_F.C), part(aux, ot, TERMS_F.g)
    tau_prev = part(ci, offsets(INPUT_SPEC, n, 0), INPUT_F.tau_prev)
    for i in range(n):
        ga[i] = g[i]
        tau_prev[i] = tau_J[i]
        for j in range(n):
            Ca[i * n + j] = C[i, j]
            Mf[i, j] = M_upper[i, j] if i <= j else M_upper[j, i]
    r = part(ws, o, SENSE_F.r)
    w_zero = part(ws, o, SENSE_F.w_zero)
    neg = np.empty(n)
    momentum_step(S, hp, aux, k, dt, q, dq, Mf, g, J, w_zero, ci, ws, np.empty(0), neg)
    tare = part(ws, o, SENSE_F.tare)
    for i in range(n):
        r[i] = -neg[i] - tare[i]
    # F = (Jᵀ)⁺ r: J = U diag(s) Vt, so (Jᵀ)⁺ = U diag(1/s) Vt (s ≤ rcond·s_max dropped)
    m = J.shape[0]
    U, s, Vt = np.empty((m, m)), np.empty(m), np.empty((m, n))
    row_svd(J, U, s, Vt)
    cut = params[op[SENSE_PARAMS_F.rcond]] * s[0]
    y = np.zeros(m)
    for a in range(m):
        if s[a] > cut:
            acc = 0.0
            for i in range(n):
                acc += Vt[a, i] * r[i]
            y[a] = acc / s[a]
    w = part(ws, o, SENSE_F.w)
    for b in range(m):
        acc = 0.0
        for a in range(m):
            acc += U[b, a] * y[a]
        w[b] = -acc  # the wrench of the tool on the surface: −F
    normal = part(params, op, SENSE_PARAMS_F.normal)
    has_normal = params[op[SENSE_PARAMS_F.has_normal]] != 0.0
    if has_normal:
        f_n = -(w[0] * normal[0] + w[1] * normal[1] + w[2] * normal[2])
    else:
        f_n = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    ws[o[SENSE_F.f_n]] = f_n
    ws[o[SENSE_F.f_c]] = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) \
        if f_n > params[op[SENSE_PARAMS_F.contact_threshold]] else 0.0
    if f_n > params[op[SENSE_PARAMS_F.max_contact_force]]:
        return CONTACT_FORCE
    lo, hi = part(params, op, SENSE_PARAMS_F.box_min), part(params, op, SENSE_PARAMS_F.box_max)
    for i in range(3):
        if p[i] < lo[i] or p[i] > hi[i]:
            ws[o[SENSE_F.axis]] = i
            return WORKSPACE
    if f_n > params[op[SENSE_PARAMS_F.contact_threshold]]:
        ws[o[SENSE_F.touched]] = 1.0
    bound = params[op[SENSE_PARAMS_F.approach_speed]]
    if has_normal and np.isfinite(bound) and ws[o[SENSE_F.touched]] == 0.0:
        v = 0.0
        for i in range(3):
            vi = 0.0
            for j in range(n):
                vi += J[i, j] * dq[j]
            v -= vi * normal[i]
        ws[o[SENSE_F.v]] = v
        if v > bound:
            return APPROACH_SPEED
    return ENVELOPE_OK


@kernel
def command_step(tau, g, q, dq, hold, t, last, params, out):  # pragma: no cover - compiled
    """τ − g, blended from the hold, filtered, rate-limited, then checked (the module's docstring).

    Args:
        tau: (n,) the controller's torque, N·m; g: (n,) the gravity the robot adds.
        q, dq: (n,) the state of the sample; hold: (n,) the hold's posture, rad.
        t: s since the run's start (the hand-over's clock).
        last: (n,) the command sent last (libfranka's τ_J_d), N·m; becomes this one.
        params: :data:`COMMAND_PARAMS`; out: :data:`COMMAND`.

    Returns:
        A code of this module (``LIMITS_OK`` … ``POSITION_LIMIT``).
    """
    n = tau.size
    op = offsets(COMMAND_PARAMS_SPEC, n, 0)
    o = offsets(COMMAND_SPEC, n, 0)
    cmd, sent = part(out, o, COMMAND_F.cmd), part(out, o, COMMAND_F.sent)
    kp, kd = part(params, op, COMMAND_PARAMS_F.kp), part(params, op, COMMAND_PARAMS_F.kd)
    handover = params[op[COMMAND_PARAMS_F.handover]]
    blend = t < handover
    s = 1.0
    if blend and handover > 0.0:  # franka_shaping.blend_weight
        u = min(max(t / handover, 0.0), 1.0)
        s = u * u * (3.0 - 2.0 * u)
    cutoff = params[op[COMMAND_PARAMS_F.cutoff]]
    a = 0.0
    if cutoff > 0.0 and cutoff < _LOWPASS_OFF:
        a = 1e-3 / (1e-3 + 1.0 / (2.0 * np.pi * cutoff))
    rate_max = part(params, op, COMMAND_PARAMS_F.rate_max)
    rate_limit = params[op[COMMAND_PARAMS_F.rate_limit]] != 0.0
    limited = False
    for i in range(n):
        c = tau[i] - g[i]
        cmd[i] = c
        x = c
        if blend:
            x = (1.0 - s) * (kp[i] * (hold[i] - q[i]) - kd[i] * dq[i]) + s * c
        if a > 0.0:
            x = a * x + (1.0 - a) * last[i]
        y = x
        if rate_limit:  # franka::limitRate
            y = last[i] + min(max((x - last[i]) / 1e-3, -rate_max[i]), rate_max[i]) * 1e-3
            if abs(y - x) > 1e-12 * (1.0 + abs(x)):
                limited = True
        sent[i] = y
        last[i] = y
    out[o[COMMAND_F.limited]] = 1.0 if limited else 0.0
    for i in range(n):
        if not (np.isfinite(sent[i]) and np.isfinite(q[i]) and np.isfinite(dq[i])):
            return NON_FINITE
    tau_max = part(params, op, COMMAND_PARAMS_F.tau_max)
    for i in range(n):
        if abs(sent[i]) > tau_max[i]:
            out[o[COMMAND_F.joint]] = i
            return TORQUE_LIMIT
    dq_max = part(params, op, COMMAND_PARAMS_F.dq_max)
    for i in range(n):
        if abs(dq[i]) > dq_max[i]:
            out[o[COMMAND_F.joint]] = i
            return VELOCITY_LIMIT
    lo, hi = part(params, op, COMMAND_PARAMS_F.q_lo), part(params, op, COMMAND_PARAMS_F.q_hi)
    for i in range(n):
        if q[i] < lo[i] or q[i] > hi[i]:
            out[o[COMMAND_F.joint]] = i
            return POSITION_LIMIT
    return LIMITS_OK

