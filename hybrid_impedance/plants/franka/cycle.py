"""The Franka plant's compiled cycle: the Python side of :mod:`hybrid_impedance.kernels.franka`.

Per sample, four Pinocchio calls on a ``pin.Data`` of the cycle's own (Ĉ(q, q̇),
ĝ(q), M̂(q) by CRBA, and the tool Jacobian, whose call also places the tool frame)
and one kernel each side of the controller; the workspaces are allocated once.
The plant's Python path (``plant.franka.cycle: python``) is the reference.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...kernels import franka as _kf
from ...kernels.observers import MOMENTUM, MOMENTUM_PARAMS
from ...robot.model import RobotModel
from ...robot.momentum import positive_gain

__all__ = ["CompiledCycle"]

_LWA = pin.LOCAL_WORLD_ALIGNED


class CompiledCycle:
    """The observer, wrench, envelope and command of one Franka plant, compiled.

    Args:
        nominal: the nominal model (n joints); the cycle keeps a data of its own.
        gain: K_O of the observer, 1/s (scalar or (n,)).
        sense_params: the envelope's constants, :data:`~hybrid_impedance.kernels.franka.
            SENSE_PARAMS` as a dict of field → value.
        command_params: Franka's limits and the shaping,
            :data:`~hybrid_impedance.kernels.franka.COMMAND_PARAMS` as a dict.
        dt: the sample period, s.

    Attributes:
        r: (n,) the last tared residual, N·m (a view of the workspace).
        w: (6,) the last wrench of the tool on the surface, world axes at the tool.
        g: (n,) ĝ(q) of the last sample, N·m.
        cmd, sent: (n,) the last τ − g and the command to send, N·m.
        code: the last kernel's code (:mod:`hybrid_impedance.kernels.franka`).
    """

    def __init__(self, nominal: RobotModel, gain, sense_params: dict, command_params: dict,
                 dt: float = 1e-3):
        n = self.n = nominal.n
        self.dt = float(dt)
        self._pm, self._data, self._fid = nominal.model, nominal.model.createData(), \
            nominal.tool_id
        self._p = self._data.oMf[self._fid].translation  # live: placed by the Jacobian's call
        self.S = np.zeros(MOMENTUM.size(n=n))
        self.hp = np.zeros(MOMENTUM_PARAMS.size(n=n))
        self.hp[MOMENTUM_PARAMS.slice("decay", n=n)] = np.exp(
            -positive_gain(gain, n, "observer_gain") * self.dt)
        self.ws = np.zeros(_kf.SENSE.size(n=n))
        v = _kf.SENSE.views(self.ws, n=n)
        self.r, self.w, self._tare = v["r"], v["w"], v["tare"]
        self._f_n, self._f_c = _kf.SENSE.slice("f_n", n=n).start, \
            _kf.SENSE.slice("f_c", n=n).start
        self._v, self._touched = _kf.SENSE.slice("v", n=n).start, \
            _kf.SENSE.slice("touched", n=n).start
        self._axis = _kf.SENSE.slice("axis", n=n).start
        self.sense_params = self._pack(_kf.SENSE_PARAMS, sense_params, n)
        # the move and the tare: the observer alone, no envelope (everything inf)
        self.quiet_params = self.sense_params.copy()
        quiet = _kf.SENSE_PARAMS.views(self.quiet_params)
        for f in ("box_max", "max_contact_force", "approach_speed"):
            quiet[f][:] = np.inf
        quiet["box_min"][:] = -np.inf
        self.command_params = self._pack(_kf.COMMAND_PARAMS, command_params, n)
        self.out = np.zeros(_kf.COMMAND.size(n=n))
        c = _kf.COMMAND.views(self.out, n=n)
        self.cmd, self.sent = c["cmd"], c["sent"]
        self._limited = _kf.COMMAND.slice("limited", n=n).start
        self._joint = _kf.COMMAND.slice("joint", n=n).start
        self.g = np.zeros(n)
        self.k = 0
        self.code = 0

    @staticmethod
    def _pack(layout, values: dict, n: int) -> np.ndarray:
        a = np.zeros(layout.size(n=n))
        for name, sl in layout.slices(n=n).items():
            a[sl] = values[name]
        return a

    # ------------------------------------------------------------ the sense half

    def reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Start the observer at (q, q̇): r = 0 (the first update starts it); no tare."""
        self.k = 0
        self._tare[:] = 0.0
        self.ws[self._touched] = 0.0
        self.S[:] = 0.0
        self.observe(q, dq, np.zeros(self.n))

    def observe(self, q: np.ndarray, dq: np.ndarray, tau_J: np.ndarray) -> np.ndarray:
        """The observer's update alone (the move, the tare): the residual r (n,), a view."""
        self._step(q, dq, tau_J, self.quiet_params)
        return self.r

    def tare(self, r0: np.ndarray) -> None:
        """Take r0 (n,) N·m as the residual's zero from the next sample on; the tool untouched."""
        self._tare[:] = r0
        self.ws[self._touched] = 0.0

    def sense(self, q: np.ndarray, dq: np.ndarray, tau_J: np.ndarray) -> int:
        """One sample: observer, tare, wrench, envelope; the code (0: within the envelope)."""
        return self._step(q, dq, tau_J, self.sense_params)

    def _step(self, q, dq, tau_J, params) -> int:
        pm, data = self._pm, self._data
        C = pin.computeCoriolisMatrix(pm, data, q, dq)
        g = pin.computeGeneralizedGravity(pm, data, q)
        M = pin.crba(pm, data, q)
        J = pin.computeFrameJacobian(pm, data, q, self._fid, _LWA)
        self.g[:] = g
        self.code = _kf.sense_step(self.S, self.hp, self.k, self.dt, q, dq, tau_J, M, C, g, J,
                                   self._p, self.ws, params)
        self.k += 1
        return self.code

    @property
    def f_n(self) -> float:
        """The last normal force of the tool on the surface, N."""
        return float(self.ws[self._f_n])

    @property
    def f_c(self) -> float:
        """The last contact force (|f| over the contact threshold, else 0), N."""
        return float(self.ws[self._f_c])

    @property
    def touched(self) -> bool:
        """Whether the tool touched the surface since the tare."""
        return bool(self.ws[self._touched])

    # ---------------------------------------------------------- the command half

    def command(self, tau: np.ndarray, g: np.ndarray, q: np.ndarray, dq: np.ndarray,
                hold: np.ndarray, t: float, last: np.ndarray) -> int:
        """τ − g shaped and checked into :attr:`cmd`, :attr:`sent`; ``last`` (n,) updated.

        Returns:
            The code (0: within Franka's limits).
        """
        self.code = _kf.command_step(tau, g, q, dq, hold, t, last, self.command_params,
                                     self.out)
        return self.code

    @property
    def limited(self) -> bool:
        """Whether the rate limit changed the last command."""
        return bool(self.out[self._limited])
