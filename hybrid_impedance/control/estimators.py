"""Causal estimators of the task-space acceleration that ε needs (eq 18, 20, 21).

ε of the interval [t_{k−1}, t_k] is ẍ_t(t_{k−1}) − ẍ, where ẍ is the arm's
task acceleration over that interval. The paper does not say how ẍ is
obtained (its conclusion names "a more accurate estimation of the cartesian
accelerations" as future work). Each estimator here has one job: from the
task samples up to t_k (never later: they are causal), estimate ẍ.

- ``ideal``: the exact mean acceleration over the interval, (ẋ_k − ẋ_{k−1})/dt
  of the TRUE task velocity — an oracle no real controller has, the
  reference every other estimator is compared with (and today's behaviour).
- ``finite_difference``: the same formula on the measured velocity.
- ``filtered``: the finite difference, then a causal low-pass (Butterworth,
  scipy.signal.butter, run sample by sample), or a causal Savitzky–Golay
  differentiator (a polynomial fitted to the last ``window`` measured
  velocities, differentiated at the newest one).
- ``kalman``: a kinematic Kalman filter per task axis on the state
  (x, ẋ, ẍ) with a white-jerk model, fed the measured task position and
  velocity; model-free (no dynamics of the arm).

All take (and return) task vectors of length m.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from .. import registry
from ..errors import ParameterError
from ..kernels import control as _kc
from .filters import SOSFilter, lowpass_sos

__all__ = ["AccelerationEstimator", "AccelerationSpec", "EstimatorName", "ESTIMATORS",
           "FILTERED_ENTRY", "FILTER_METHODS", "FINITE_DIFFERENCE_ENTRY", "IDEAL_ENTRY",
           "KALMAN_ENTRY", "FilteredDifference", "FilterMethod", "FiniteDifference",
           "IdealAcceleration", "KinematicKalman", "TaskSample"]


EstimatorName = Literal["ideal", "finite_difference", "filtered", "kalman"]
FilterMethod = Literal["butterworth", "savgol"]
#: The built-in estimators (others register in :data:`hybrid_impedance.registry.ESTIMATORS`).
ESTIMATORS: tuple[str, ...] = get_args(EstimatorName)
FILTER_METHODS: tuple[str, ...] = get_args(FilterMethod)


@dataclass(frozen=True)
class TaskSample:
    """The task-space signals at one control sample.

    Attributes:
        x: (m,) measured task coordinates (m, rad).
        dx: (m,) measured task velocity J_task q̇ (m/s, rad/s).
        dx_true: (m,) the true task velocity (only the ``ideal`` oracle reads it).
    """

    x: np.ndarray
    dx: np.ndarray
    dx_true: np.ndarray


class AccelerationEstimator(ABC):
    """Estimates the task acceleration from samples, causally.

    :meth:`reset` with the first sample of a run, then :meth:`update` with each
    next one; update returns the estimate of ẍ (m,) over the interval that
    ends at that sample, from that sample and earlier ones only.
    """

    uses_truth: bool = False  # True only for the ideal oracle

    def __init__(self, dt: float):
        self.dt = float(dt)

    @abstractmethod
    def reset(self, sample: TaskSample) -> None:
        """Start a run at its first sample."""

    @abstractmethod
    def update(self, sample: TaskSample) -> np.ndarray:
        """The acceleration estimate (m,) after the next sample."""


class FiniteDifference(AccelerationEstimator):
    """(ẋ_k − ẋ_{k−1}) / dt of the measured velocity."""

    _velocity = "dx"  # the TaskSample field differentiated

    def reset(self, sample: TaskSample) -> None:
        """Start a run at its first sample."""
        self._prev = getattr(sample, self._velocity)

    def update(self, sample: TaskSample) -> np.ndarray:
        """The acceleration estimate (m,) after the next sample."""
        v = np.asarray(getattr(sample, self._velocity), dtype=float)
        a = np.empty(v.size)
        _kc.finite_difference(v, np.asarray(self._prev, dtype=float), self.dt, a)
        self._prev = v
        return a


class IdealAcceleration(FiniteDifference):
    """The exact mean acceleration (ẋ_k − ẋ_{k−1}) / dt of the true velocity (an oracle)."""

    uses_truth = True
    _velocity = "dx_true"


class FilteredDifference(AccelerationEstimator):
    """A causally filtered derivative of the measured velocity.

    Args:
        dt: control period, s.
        method: ``butterworth`` (the finite difference through a low-pass of
            ``order`` at ``cutoff`` Hz) or ``savgol`` (a polynomial of
            ``polyorder`` fitted to the last ``window`` velocities by least
            squares, its slope at the newest sample: scipy.signal.savgol_coeffs
            with pos = window − 1, so no future sample enters).
        cutoff: Hz, below the Nyquist frequency (butterworth).
        order: filter order (butterworth).
        window, polyorder: the Savitzky–Golay window (samples) and degree.
    """

    def __init__(self, dt: float, method: str = "butterworth", cutoff: float = 50.0,
                 order: int = 2, window: int = 15, polyorder: int = 2):
        super().__init__(dt)
        if method not in FILTER_METHODS:
            raise ParameterError("method", f"unknown filter method "
                                 f"'{method}'; valid: {', '.join(FILTER_METHODS)}")
        self.method = method
        if method == "butterworth":
            if not 0 < cutoff < 0.5 / dt:
                raise ParameterError("cutoff", f"{cutoff:g} Hz is not "
                                     f"between 0 and the Nyquist frequency {0.5 / dt:g} Hz")
            self._sos = lowpass_sos("butterworth", cutoff, dt, order)
        else:
            if not (isinstance(window, int) and isinstance(polyorder, int)
                    and 1 <= polyorder < window):
                raise ParameterError("window", f"the Savitzky–Golay window "
                                     f"({window!r}) must be a whole number above polyorder "
                                     f"({polyorder!r}) >= 1")
            # coefficients for a dot product with the window, oldest sample first
            from scipy import signal  # on first use: importing scipy.signal costs ~2 s

            self._coef = signal.savgol_coeffs(window, polyorder, deriv=1, delta=dt,
                                              pos=window - 1, use="dot")
            self.window = window

    def reset(self, sample: TaskSample) -> None:
        """Start a run at its first sample."""
        self._prev = sample.dx
        if self.method == "butterworth":
            self._lp = SOSFilter(self._sos, len(sample.dx))
            self._lp(np.zeros(len(sample.dx)))  # at rest before the run: steady at ẍ = 0
        else:
            # the window starts full of the first velocity (at rest before the run)
            self._buf = np.tile(sample.dx, (self.window, 1))

    def update(self, sample: TaskSample) -> np.ndarray:
        """The acceleration estimate (m,) after the next sample."""
        if self.method == "butterworth":
            a = self._lp((sample.dx - self._prev) / self.dt)
            self._prev = sample.dx
            return a
        self._buf = np.vstack([self._buf[1:], sample.dx])
        return self._coef @ self._buf


class KinematicKalman(AccelerationEstimator):
    """A kinematic Kalman filter per task axis: state s = (x, ẋ, ẍ), white jerk.

    Model (per axis, exact discretisation over dt of a white jerk of
    spectral density ``jerk_psd``):

        s_k = F s_{k−1} + w,  F = [[1, dt, dt²/2], [0, 1, dt], [0, 0, 1]],
        Q = q [[dt⁵/20, dt⁴/8, dt³/6], [dt⁴/8, dt³/3, dt²/2], [dt³/6, dt²/2, dt]],

    measured y_k = (x, ẋ) + v with R = diag(σ_x², σ_v²). The state starts at
    the first sample with zero acceleration and a covariance of R on
    position and velocity and (√q_0)² on acceleration. No model of the arm
    is used. The estimate returned is the filtered ẍ at the newest sample.

    Args:
        dt: control period, s.
        jerk_psd: q, (m/s³)²·s: larger follows faster, smaller smooths more.
        position_noise: σ_x, m (rad), of the measured task position.
        velocity_noise: σ_v, m/s (rad/s), of the measured task velocity.
    """

    def __init__(self, dt: float, jerk_psd: float = 1e4, position_noise: float = 1e-5,
                 velocity_noise: float = 1e-3):
        super().__init__(dt)
        for key, v in (("jerk_psd", jerk_psd), ("position_noise", position_noise),
                       ("velocity_noise", velocity_noise)):
            if not np.isfinite(v) or not v > 0:
                raise ParameterError(key, f"must be a positive number, got {v!r}")
        h = self.dt
        self.F = np.array([[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
        self.Q = jerk_psd * np.array([[h**5 / 20, h**4 / 8, h**3 / 6],
                                      [h**4 / 8, h**3 / 3, h**2 / 2],
                                      [h**3 / 6, h**2 / 2, h]])
        self.R = np.diag([position_noise**2, velocity_noise**2])
        self.P0 = np.diag([position_noise**2, velocity_noise**2, jerk_psd * h])

    def reset(self, sample: TaskSample) -> None:
        """Start a run at its first sample."""
        m = len(sample.x)
        self.s = np.zeros((m, 3))
        self.s[:, 0], self.s[:, 1] = sample.x, sample.dx
        # Every axis has the same model, noise and start covariance, so they
        # share one covariance P and one gain K (the states differ).
        self.P = self.P0.copy()

    def update(self, sample: TaskSample) -> np.ndarray:
        """The acceleration estimate (m,) after the next sample."""
        F = self.F
        s = self.s @ F.T                                  # predict, (m, 3)
        P = F @ self.P @ F.T + self.Q                     # (3, 3)
        S = P[:2, :2] + self.R                            # innovation covariance (2, 2)
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        S_inv = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
        K = P[:, :2] @ S_inv                              # P Hᵀ S⁻¹, (3, 2)
        y = np.stack([sample.x - s[:, 0], sample.dx - s[:, 1]], axis=1)  # (m, 2)
        self.s = s + y @ K.T
        self.P = P - K @ P[:2, :]
        return self.s[:, 2].copy()


@dataclass(frozen=True)
class AccelerationSpec:
    """Which estimator ε uses, and its settings (see the classes for their meaning).

    Attributes:
        estimator: ``ideal`` (default: today's oracle), ``finite_difference``,
            ``filtered`` or ``kalman``.
        method, cutoff, order, window, polyorder: of ``filtered``.
        jerk_psd, position_noise, velocity_noise: of ``kalman``.
    """

    estimator: EstimatorName = "ideal"
    method: FilterMethod = "butterworth"
    cutoff: float = 50.0
    order: int = 2
    window: int = 15
    polyorder: int = 2
    jerk_psd: float = 1e4
    position_noise: float = 1e-5
    velocity_noise: float = 1e-3

    def __post_init__(self):
        if self.estimator not in ESTIMATORS:
            raise ParameterError("estimator", f"unknown estimator "
                                 f"'{self.estimator}'; valid: {', '.join(ESTIMATORS)}")
        if self.method not in FILTER_METHODS:
            raise ParameterError("method", f"unknown filter method "
                                 f"'{self.method}'; valid: {', '.join(FILTER_METHODS)}")
        for key, lo in (("order", 1), ("window", 2), ("polyorder", 1)):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo \
                    or (key == "order" and v > 8):
                raise ParameterError(key, f"must be a whole number >= {lo}"
                                     f"{' and <= 8' if key == 'order' else ''}, got {v!r}")
        for key in ("cutoff", "jerk_psd", "position_noise", "velocity_noise"):
            v = getattr(self, key)
            if isinstance(v, bool) or not np.isfinite(v) or not v > 0:
                raise ParameterError(key, f"must be a positive number, got {v!r}")

    def build(self, dt: float) -> AccelerationEstimator:
        """The estimator for control period dt (s).

        Raises:
            ParameterError: a setting out of range for dt (named).
        """
        if self.estimator == "ideal":
            return IdealAcceleration(dt)
        if self.estimator == "finite_difference":
            return FiniteDifference(dt)
        if self.estimator == "filtered":
            return FilteredDifference(dt, self.method, self.cutoff, self.order, self.window,
                                      self.polyorder)
        return KinematicKalman(dt, self.jerk_psd, self.position_noise, self.velocity_noise)


def build(spec: AccelerationSpec, ctx: registry.EstimatorContext) -> AccelerationEstimator:
    """The registry's factory of the built-in estimators: ``spec.build(ctx.dt)``."""
    return spec.build(ctx.dt)


# the package's entry points (group hybrid_impedance.estimators), one per name; registered
# from hybrid_impedance.entry_points as a plug-in's ENTRY is
IDEAL_ENTRY = registry.Entry("ideal", AccelerationSpec, build)
FINITE_DIFFERENCE_ENTRY = registry.Entry("finite_difference", AccelerationSpec, build)
FILTERED_ENTRY = registry.Entry("filtered", AccelerationSpec, build)
KALMAN_ENTRY = registry.Entry("kalman", AccelerationSpec, build)
