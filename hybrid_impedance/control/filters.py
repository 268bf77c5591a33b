"""Causal low-pass filters run one sample at a time: what a sensor or an estimator smooths with.

Used by the force sensor's filter (:mod:`hybrid_impedance.simulation.sensors`) and the
filtered-difference acceleration estimator (:mod:`.estimators`); in the control layer
because a real controller runs them on what it measures.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError


def lowpass_sos(kind: str, cutoff: float, dt: float, order: int = 2) -> np.ndarray:
    """Second-order sections (k, 6) of a causal low-pass at ``cutoff`` Hz, sampled at dt s.

    ``first_order``: y_k = y_{k−1} + a (x_k − y_{k−1}), a = 1 − exp(−2π f_c dt),
    the exact zero-order-hold discretisation of 1 / (1 + s/ω_c) (unit DC gain).
    ``butterworth``: :func:`scipy.signal.butter` (bilinear, pre-warped) of ``order``.
    """
    from scipy import signal  # on first use: importing scipy.signal costs ~2 s

    if kind == "first_order":
        a = -np.expm1(-2.0 * np.pi * cutoff * dt)
        return signal.tf2sos([a, 0.0], [1.0, a - 1.0])
    if kind == "butterworth":
        return signal.butter(order, cutoff, btype="low", output="sos", fs=1.0 / dt)
    raise ParameterError("filter", f"unknown filter '{kind}'")


class SOSFilter:
    """A causal IIR filter run one sample at a time on a vector signal.

    Direct form II transposed per second-order section (what
    :func:`scipy.signal.sosfilt` does), without its per-call overhead.

    Args:
        sos: (k, 6) second-order sections.
        width: length of the vector signal.
    """

    def __init__(self, sos: np.ndarray, width: int):
        self.sos = np.asarray(sos, dtype=float)
        self.width = width
        from scipy import signal  # on first use: importing scipy.signal costs ~2 s

        self._zi0 = signal.sosfilt_zi(self.sos)  # (k, 2) steady state for a unit input
        self.z: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state (the next sample starts at steady state)."""
        self.z = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The filtered sample for input x (width,).

        The first sample sets the state to the steady state of a constant
        input x (no start transient).
        """
        if self.z is None:
            self.z = self._zi0[:, :, None] * x[None, None, :]
        y = x
        for i, (b0, b1, b2, _, a1, a2) in enumerate(self.sos):
            z = self.z[i]
            out = b0 * y + z[0]
            z[0] = b1 * y - a1 * out + z[1]
            z[1] = b2 * y - a2 * out
            y = out
        return y
