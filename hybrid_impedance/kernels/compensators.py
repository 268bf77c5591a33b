"""The compiled compensators' one kernel signature, their kinds, and the dispatch by kind.

Every compiled compensator, built-in or plug-in, has one step kernel of this
signature (the Python protocol: :mod:`hybrid_impedance.control.compensators.base`)::

    step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi, tau) -> int

Args of the signature:
    S: (S,) its state between samples (read and written); hp: (P,) its parameters;
        aux: (A,) the per-sample terms its Python ``terms`` filled this period.
    k: the run's sample index (0: the first sample, where it starts from this sample);
        dt: the control period, s.
    q: (nq,) measured configuration; dq: (n,) joint velocity, rad/s.
    M: (n, n) M̂(q), symmetric; h: (n,) ĥ = Ĉ q̇ + ĝ, N·m; J: (6, n) the tool Jacobian
        (LOCAL_WORLD_ALIGNED); w_e: (6,) the measured wrench of the tool on the
        environment (N, N·m), world axes at the tool.
    ci: the input record :data:`.records.INPUT` (τ_prev, J_t, J̇_t q̇, f_d).
    rec: the controller's step record so far (:data:`.records.STEP`: x … ẍ_t, x_t,
        f_e and ε written; ε is zero at k = 0).
    phi: (m,) out, Φ added to ẍ_t (eq 15); tau: (n,) out, the joint torque added to
        the command, N·m. Both are zero on entry.

Returns:
    0 (OK); any other value is a fault of the compensator. The control step also
    checks that Φ and τ are finite; either way the run ends with
    :data:`.codes.COMPENSATOR_FAULT`, its samples kept.

The built-ins are dispatched by their integer kind inside the fused control
kernel (:func:`compensator_step`); a plug-in's form (``KIND_PLUGIN``) brings its
own kernel, which the controller calls between the outer-law and the
inverse-dynamics kernels.
"""

from __future__ import annotations

from . import adaptive as _adaptive
from . import integral as _integral
from . import kernel
from . import network as _net
from . import observers as _obs
from . import rbf as _rbf
from .layout import field
from .records import STEP_F, STEP_SPEC

__all__ = ["KIND_ADAPTIVE", "KIND_DISTURBANCE", "KIND_ESO", "KIND_FORCE_INTEGRAL", "KIND_MOMENTUM",
           "KIND_NETWORK", "KIND_NONE", "KIND_PLUGIN", "KIND_RBF", "KIND_TIME_DELAY",
           "compensator_step", "network_step"]


#: Kinds of the compiled built-ins (dispatched by :func:`compensator_step`), and of a
#: plug-in's form that brings its own kernel.
KIND_NONE, KIND_NETWORK, KIND_MOMENTUM, KIND_DISTURBANCE, KIND_TIME_DELAY = range(5)
KIND_RBF, KIND_ADAPTIVE = 5, 6
KIND_FORCE_INTEGRAL, KIND_ESO = 7, 8
KIND_PLUGIN = -1


@kernel
def network_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi,
                 tau):  # pragma: no cover - compiled
    """The paper's network (eq 16–26): learn from ε of the last interval, then Φ for x_t."""
    m, n = phi.size, dq.size
    if k > 0:
        _net.update(S, hp, field(rec, STEP_SPEC, STEP_F.eps, n, m))     # eq 22–26
    _net.output(S, hp, field(rec, STEP_SPEC, STEP_F.x_t, n, m))         # eq 16–21
    phi[:] = field(S, _net.NETWORK_SPEC, _net.NETWORK_F.phi, 0, m, 0,
                   int(hp[_net.HP_H]))                   # Φ, the network's output
    return 0


@kernel
def compensator_step(kind, S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi,
                     tau):  # pragma: no cover - compiled
    """The built-in compensator of ``kind``'s step (the signature of this module).

    Returns:
        Its code; 0 for ``KIND_NONE`` (Φ and τ stay zero); 1 for an unknown kind.
    """
    if kind == KIND_NONE:
        return 0
    if kind == KIND_NETWORK:
        return network_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi, tau)
    if kind == KIND_MOMENTUM:
        return _obs.momentum_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi, tau)
    if kind == KIND_DISTURBANCE:
        return _obs.disturbance_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi,
                                     tau)
    if kind == KIND_TIME_DELAY:
        return _obs.time_delay_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi,
                                    tau)
    if kind == KIND_RBF:
        return _rbf.rbf_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi, tau)
    if kind == KIND_ADAPTIVE:
        return _adaptive.adaptive_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi,
                                       tau)
    if kind == KIND_FORCE_INTEGRAL:
        return _integral.force_integral_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec,
                                             phi, tau)
    if kind == KIND_ESO:
        return _integral.eso_step(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi, tau)
    return 1
