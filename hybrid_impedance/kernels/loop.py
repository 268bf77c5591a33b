"""The fused kernels of one control period of the compiled loop (:mod:`..simulation.compiled`).

Each is a composition of the plant's, the controller's and the limits' own
kernels (no equation is written here), fused so that a period costs three
kernel calls besides the integrator's stages.

``lim`` packs the per-cycle bounds: [q_lower (n); q_upper (n); q̇_max (n);
τ fault level (n); τ saturation (n); saturate (1)].
"""

from __future__ import annotations

from . import kernel
from .control import control_step
from .limits import state_ok, torque_check
from .plant import plant_sense

#: Negative codes of :func:`period_control`.
SINGULAR, TORQUE_FAULT = -1, -2


@kernel
def period_sense(W, J, p, mv, lim):  # pragma: no cover - compiled
    """The plant's sensors at the state (:func:`.plant.plant_sense` into mv), then the state check.

    Returns:
        True when the state is finite and within its bounds.
    """
    plant_sense(W, J, p, mv)
    n, nq = int(W[0]), int(W[1])
    ny = mv.size - 8 - n
    return state_ok(mv[:nq], mv[nq:nq + n], mv[nq + n:ny], lim[:n], lim[n:2 * n],
                    lim[2 * n:3 * n])


@kernel
def period_control(Wc, S, hp, J, jdq, M, h, p, dq, ref, w_e, out, lim, tau_log,
                   tau_plant):  # pragma: no cover - compiled
    """The control step (:func:`.control.control_step`), then the torque check.

    The torque to apply goes into tau_log and the plant's held torque tau_plant.

    Returns:
        0 as commanded, 1 saturated, SINGULAR, or TORQUE_FAULT.
    """
    if not control_step(Wc, S, hp, J, jdq, M, h, p, dq, ref, w_e, out):
        return SINGULAR
    n = tau_plant.size
    code = torque_check(out[:n], lim[3 * n:4 * n], lim[4 * n:5 * n], lim[5 * n] != 0.0,
                        tau_log)
    if code == 2:
        return TORQUE_FAULT
    tau_plant[:] = tau_log
    return code
