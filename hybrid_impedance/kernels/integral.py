"""Kernels of the model-free task-space compensators: the force integral and the ESO.

Each is a step kernel of the signature of :mod:`.compensators`, reproducing its
Python reference operation for operation (the same scalar operations in the same
order on the same inputs), so that a run on either path is the same to the last bit:
:mod:`hybrid_impedance.control.compensators.force_integral` and
:mod:`hybrid_impedance.control.compensators.eso` hold the equations and their
sources. Every constant that the reference computes with numpy (K_I, the clamp L/K_I,
the ESO's gains from e^{−ω_o Δ}) is computed there, by the same expression, and
passed in the parameters, so that no libm function differs between the paths.
"""

from __future__ import annotations

from . import kernel
from .layout import Layout, offsets, part
from .records import INPUT_F, INPUT_SPEC, STEP_F, STEP_SPEC

__all__ = ["ESO", "ESO_PARAMS", "FORCE_INTEGRAL", "FORCE_INTEGRAL_PARAMS", "eso_step",
           "force_integral_step"]

#: The force integral's state: I (m), the clamped integral of f_d − f_e, N·s.
FORCE_INTEGRAL = Layout("force_integral", ("integral", "m"))
FORCE_INTEGRAL_SPEC, FORCE_INTEGRAL_F = FORCE_INTEGRAL.spec, FORCE_INTEGRAL.fields
#: Its parameters: K_I (m, 1/s; 0 on impedance axes), the clamp L / K_I (m, N·s; 0 there)
#: and M_d (m, kg or kg·m²).
FORCE_INTEGRAL_PARAMS = Layout("force_integral_params", ("KI", "m"), ("bound", "m"), ("Md", "m"))
FORCE_INTEGRAL_PARAMS_SPEC, FORCE_INTEGRAL_PARAMS_F = (FORCE_INTEGRAL_PARAMS.spec,
                                                       FORCE_INTEGRAL_PARAMS.fields)

#: The ESO's state: ẑ_1 ≈ ẋ (m), ẑ_2 ≈ f (m) and the command u = ẍ_t + Φ this sample holds (m).
ESO = Layout("eso", ("z1", "m"), ("z2", "m"), ("u", "m"))
ESO_SPEC, ESO_F = ESO.spec, ESO.fields
#: Its parameters: L_1 = 1 − p² and L_2 = (1 − p)²/Δ, p = e^{−ω_o Δ} (one each).
ESO_PARAMS = Layout("eso_params", ("L1", 1), ("L2", 1))
ESO_PARAMS_SPEC, ESO_PARAMS_F = ESO_PARAMS.spec, ESO_PARAMS.fields


@kernel
def force_integral_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi,
                        tau):  # pragma: no cover - compiled
    """I_k = clip(I_k−1 + Δ (f_d − f_e), −L/K_I, L/K_I), Φ = (K_I I_k) / M_d on force axes.

    Every sample, the first included (the reference integrates at k = 0 too); on an
    impedance axis K_I = 0 and the clamp is 0, so I and Φ stay 0 there.
    """
    n, m = dq.size, phi.size
    f_d = part(ci, offsets(INPUT_SPEC, n, m), INPUT_F.f_d)
    f_e = part(rec, offsets(STEP_SPEC, n, m), STEP_F.f_e)
    op = offsets(FORCE_INTEGRAL_PARAMS_SPEC, n, m)
    KI = part(hp, op, FORCE_INTEGRAL_PARAMS_F.KI)
    bound = part(hp, op, FORCE_INTEGRAL_PARAMS_F.bound)
    Md = part(hp, op, FORCE_INTEGRAL_PARAMS_F.Md)
    integral = part(S, offsets(FORCE_INTEGRAL_SPEC, n, m), FORCE_INTEGRAL_F.integral)
    for j in range(m):
        err = f_d[j] - f_e[j] if KI[j] > 0 else 0.0
        v = integral[j] + dt * err
        lo = -bound[j]
        v = lo if v < lo else v            # np.clip: min(max(v, lo), hi)
        v = bound[j] if v > bound[j] else v
        integral[j] = v
        phi[j] = KI[j] * v / Md[j]
    return 0


@kernel
def eso_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi,
             tau):  # pragma: no cover - compiled
    """The reduced-order linear ESO per task axis; Φ = −ẑ_2.

    At k = 0: ẑ_1 = ẋ_0, ẑ_2 = 0. Then, with the u of the last sample,
    ν = ẋ_k − (ẑ_1 + Δ (ẑ_2 + u)), ẑ_1 ← ẑ_1 + Δ (ẑ_2 + u) + L_1 ν, ẑ_2 ← ẑ_2 + L_2 ν;
    u ← ẍ_t + Φ, the command this sample holds.
    """
    n, m = dq.size, phi.size
    o = offsets(STEP_SPEC, n, m)
    dx, xdd_t = part(rec, o, STEP_F.dx), part(rec, o, STEP_F.xdd_t)
    os_ = offsets(ESO_SPEC, n, m)
    z1, z2, u = part(S, os_, ESO_F.z1), part(S, os_, ESO_F.z2), part(S, os_, ESO_F.u)
    op = offsets(ESO_PARAMS_SPEC, n, m)
    L1, L2 = part(hp, op, ESO_PARAMS_F.L1)[0], part(hp, op, ESO_PARAMS_F.L2)[0]
    for j in range(m):
        if k == 0:
            z1[j], z2[j] = dx[j], 0.0
        else:
            pred = z1[j] + dt * (z2[j] + u[j])
            nu = dx[j] - pred
            z1[j] = pred + L1 * nu
            z2[j] = z2[j] + L2 * nu
        phi[j] = -z2[j]
        u[j] = xdd_t[j] + phi[j]
    return 0
