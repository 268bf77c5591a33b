"""What the controller is given of the plant: the Sensor protocol, the built-in sensors.

The built-in :class:`Sensors` are encoders, the wrist F/T sensor and a delay; the
``sensors`` section (:class:`SensorSpec`) also chooses the acceleration estimator of ε.

The plant senses the true joint state (q, q̇) and the true wrench w_e of the
end-effector on the environment; a :class:`Sensor` turns them into what the
controller is given. :class:`Sensors` is the built-in one (``sensors.type:
standard``, registered in :data:`hybrid_impedance.registry.SENSORS`), built
from a :class:`SensorSpec`. Every model is causal (a sample depends on the present
and past only) and seeded: the same spec and seed give the same noise.

Default (:class:`SensorSpec` ``()``): ideal sensors, which return the very
arrays they are given, so every result is bit-identical to a run without
sensors.

Choices where real hardware varies (docs/beyond.md):

- an encoder of ``counts_per_rev`` counts per revolution rounds each joint
  coordinate to the nearest multiple of Δ = 2π / counts (mid-tread: the error
  is uniform on [−Δ/2, Δ/2], zero mean, variance Δ²/12). Δ is in the joint
  coordinate's unit, so a prismatic joint reads Δ metres.
- joint velocity is either ``direct`` (a velocity sensor: the true q̇ plus
  white noise of σ ``velocity_noise``) or ``finite_difference`` of the
  quantized positions, (q_k − q_{k−1}) / dt; on the first sample (no past)
  it is the true initial velocity.
- the F/T sensor adds white noise (σ ``noise`` N on each force component,
  ``torque_noise`` N·m on each torque component) and a constant ``bias``
  (N, world axes: the axes of w_e), then optionally low-passes: a
  ``first_order`` filter (the ZOH discretisation of 1 / (1 + s/ω_c)) or a
  ``butterworth`` of ``order``, designed by :func:`scipy.signal.butter`,
  run one sample at a time (second-order sections, direct form II
  transposed) from a state initialised at steady state on the first sample.
- ``delay`` whole control samples apply to every measured signal; before
  ``delay`` samples exist the first measurement is held.
- no oracle by default (issue 26, item 7): a section that gives no
  ``acceleration`` gets the ideal estimator only while every sensor is ideal
  (then ε is what it always was); with any non-ideal sensor it gets the
  causal kinematic Kalman filter at its documented settings
  (:data:`CAUSAL_DEFAULT`, :meth:`SensorSpec.estimator`), never the oracle,
  which reads the true velocity. An explicit ``acceleration`` is kept as given.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal, Protocol, get_args, runtime_checkable

import numpy as np

from .. import registry
from ..control.estimators import AccelerationSpec
from ..control.filters import SOSFilter, lowpass_sos
from ..errors import ParameterError

__all__ = ["CAUSAL_DEFAULT", "ENTRY", "EncoderSpec", "FORCE_FILTERS", "ForceFilter",
           "ForceSensorSpec", "Sensor", "SensorReading", "Sensors", "SensorSpec", "true_task",
           "TrueTask", "VELOCITY_SOURCES", "VelocitySource"]


VelocitySource = Literal["direct", "finite_difference"]
ForceFilter = Literal["none", "first_order", "butterworth"]
VELOCITY_SOURCES: tuple[str, ...] = get_args(VelocitySource)
FORCE_FILTERS: tuple[str, ...] = get_args(ForceFilter)
# A fixed second entry of the seed sequence gives the sensors their own random
# stream, independent of the network's (which uses the bare case seed).
_SENSOR_STREAM = 13
#: The estimator of ε's acceleration when any sensor is not ideal and the section
#: names none: the kinematic Kalman filter at its documented settings (docs/beyond.md).
CAUSAL_DEFAULT = AccelerationSpec("kalman")


@dataclass(frozen=True)
class EncoderSpec:
    """Joint encoders.

    Attributes:
        counts_per_rev: counts per revolution (None: no quantization).
        velocity: ``direct`` (true q̇ + noise) or ``finite_difference`` of the
            quantized positions.
        velocity_noise: σ of the white noise on a ``direct`` velocity, rad/s.
    """

    counts_per_rev: int | None = None
    velocity: VelocitySource = "direct"
    velocity_noise: float = 0.0

    def __post_init__(self):
        c = self.counts_per_rev
        if c is not None and (isinstance(c, bool) or not isinstance(c, int | np.integer)
                              or c < 1):
            raise ParameterError("counts_per_rev",
                                 f"must be a positive whole number of counts, got {c!r}")
        if self.velocity not in VELOCITY_SOURCES:
            raise ParameterError("velocity", f"unknown velocity source "
                                 f"'{self.velocity}'; valid: {', '.join(VELOCITY_SOURCES)}")
        _sigma("velocity_noise", self.velocity_noise)

    @property
    def quantum(self) -> float | None:
        """Δ = 2π / counts_per_rev, rad (None: no quantization)."""
        return None if self.counts_per_rev is None else 2.0 * np.pi / self.counts_per_rev

    @property
    def ideal(self) -> bool:
        """True when the encoders return the true state."""
        return self.counts_per_rev is None and self.velocity == "direct" \
            and self.velocity_noise == 0.0


@dataclass(frozen=True)
class ForceSensorSpec:
    """The wrist force/torque sensor.

    Attributes:
        noise: σ of the white noise on each force component, N.
        torque_noise: σ of the white noise on each torque component, N·m.
        bias: (3,) constant force offset, N, world axes.
        filter: ``none``, ``first_order`` or ``butterworth`` low-pass.
        cutoff: the filter's cut-off frequency, Hz (below the Nyquist
            frequency 1 / (2 dt)).
        order: the Butterworth filter's order.
    """

    noise: float = 0.0
    torque_noise: float = 0.0
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    filter: ForceFilter = "none"
    cutoff: float | None = None
    order: int = 2

    def __post_init__(self):
        _sigma("noise", self.noise)
        _sigma("torque_noise", self.torque_noise)
        b = np.asarray(self.bias, dtype=float)
        if b.shape != (3,) or not np.all(np.isfinite(b)):
            raise ParameterError("bias", f"needs 3 finite values (N, world axes), "
                                 f"got {self.bias!r}")
        object.__setattr__(self, "bias", tuple(float(v) for v in b))
        if self.filter not in FORCE_FILTERS:
            raise ParameterError("filter", f"unknown filter '{self.filter}'; "
                                 f"valid: {', '.join(FORCE_FILTERS)}")
        if self.filter != "none":
            if self.cutoff is None or not np.isfinite(self.cutoff) or not self.cutoff > 0:
                raise ParameterError("cutoff", f"the {self.filter} filter needs "
                                     f"a positive cut-off in Hz, got {self.cutoff!r}")
        if isinstance(self.order, bool) or not isinstance(self.order, int | np.integer) \
                or not 1 <= self.order <= 8:
            raise ParameterError("order", f"must be a whole number from 1 to 8, "
                                 f"got {self.order!r}")

    @property
    def ideal(self) -> bool:
        """True when the sensor returns the true wrench."""
        return self.noise == 0.0 and self.torque_noise == 0.0 and not any(self.bias) \
            and self.filter == "none"


@dataclass(frozen=True)
class SensorSpec:
    """All sensors of a run and the estimator of ε's acceleration (default: ideal).

    The ``sensors`` section of a case (``ContactExperiment(sensors=...)``).

    Attributes:
        encoder: the joint encoders.
        force: the wrist F/T sensor.
        delay: measurement delay, whole control samples (≥ 0).
        acceleration: the estimator of the task acceleration in ε
            (:class:`~hybrid_impedance.control.estimators.AccelerationSpec`, or a
            plug-in's section); None (the default): :meth:`estimator` chooses, the
            ideal oracle only while every sensor is ideal.
        seed: seed of the noise (None: the case's ``seed``); the noise draws
            from its own stream of it, independent of the network's.
        type: ``standard``, this model's name in :data:`hybrid_impedance.registry.SENSORS`
            (left out of a saved config).
    """

    encoder: EncoderSpec = field(default_factory=EncoderSpec)
    force: ForceSensorSpec = field(default_factory=ForceSensorSpec)
    delay: int = 0
    acceleration: Annotated[AccelerationSpec | Any, registry.ESTIMATORS.choice()] | None = None
    seed: int | None = None
    type: Literal["standard"] = "standard"

    def __post_init__(self):
        d = self.delay
        if isinstance(d, bool) or not isinstance(d, int | np.integer) or d < 0:
            raise ParameterError("delay", f"must be a whole number of control samples "
                                 f">= 0, got {d!r}")
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, int | np.integer)
                                      or self.seed < 0):
            raise ParameterError("seed", f"must be a whole number >= 0, got {self.seed!r}")

    @property
    def ideal(self) -> bool:
        """True when the controller is given exactly what the plant senses."""
        return self.encoder.ideal and self.force.ideal and self.delay == 0

    @property
    def estimator(self) -> Any:
        """The section of ε's acceleration estimator this spec chooses.

        ``acceleration`` as given; without one, the ideal oracle while every
        sensor is ideal (the result it always gave), else :data:`CAUSAL_DEFAULT`.
        """
        if self.acceleration is not None:
            return self.acceleration
        return AccelerationSpec() if self.ideal else CAUSAL_DEFAULT

    def check(self, dt: float) -> None:
        """Checks that need the control period dt (s): cut-offs below Nyquist.

        Raises:
            ParameterError: on ``force.cutoff`` or ``acceleration.<its setting>``.
        """
        f = self.force
        nyquist = 0.5 / dt
        if f.filter != "none" and f.cutoff is not None and not f.cutoff < nyquist:
            raise ParameterError("force.cutoff", f"{f.cutoff:g} Hz is at or above the "
                                 f"Nyquist frequency {nyquist:g} Hz of the {dt:g} s control "
                                 "period")
        try:
            registry.ESTIMATORS.build(self.estimator, registry.EstimatorContext(dt))
        except ParameterError as exc:
            raise ParameterError(f"acceleration.{exc.key}", exc.message) from None


def _sigma(key: str, v: float) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating) \
            or not np.isfinite(v) or v < 0:
        raise ParameterError(key, f"a noise σ must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class SensorReading:
    """What the controller is given at one control sample.

    Attributes:
        q: (n,) measured joint positions, rad.
        dq: (n,) measured joint velocities, rad/s.
        w_e: (6,) measured wrench of the end-effector on the environment,
            world axes at the tool (force N, torque N·m).
    """

    q: np.ndarray
    dq: np.ndarray
    w_e: np.ndarray


@runtime_checkable
class Sensor(Protocol):
    """What stands between the plant and the controller, as the simulation loop sees it.

    The loop calls :meth:`reset` once at the start of a run, then
    :meth:`measure` once per control sample, in order (k = 0, 1, ...).
    Built from its config section by a factory ``(spec, n, dt) -> Sensor``
    registered in :data:`hybrid_impedance.registry.SENSORS`; :class:`Sensors`
    is the built-in one.

    Attributes:
        ideal: True when :meth:`measure` returns what it is given, unchanged
            (the loop then logs no separate true signals and may take the
            compiled path).
    """

    ideal: bool

    def reset(self) -> None:
        """Start a run: the random stream, filters and delay lines from their start."""

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray, w_e: np.ndarray) -> SensorReading:
        """What the controller is given at sample k.

        Args:
            k: the control sample, 0, 1, ... (called once each, in order).
            q: (n,) true joint positions, rad (m on prismatic joints).
            dq: (n,) true joint velocities, rad/s (m/s).
            w_e: (6,) true wrench of the end-effector on the environment,
                world axes at the tool point, [force N; torque N·m].

        Returns:
            The measured q (n,), dq (n,) and w_e (6,), same units and frames.
        """


class Sensors:
    """The sensors of one run (the built-in :class:`Sensor`): :meth:`reset`, then :meth:`measure`.

    Args:
        spec: what to model (and the seed of its noise).
        n: number of joints.
        dt: control period, s.
    """

    def __init__(self, spec: SensorSpec, n: int, dt: float):
        spec.check(dt)
        self.spec, self.n, self.dt = spec, n, float(dt)
        self.seed = 0 if spec.seed is None else int(spec.seed)
        f = spec.force
        # (a filter always has a cut-off: ForceSensorSpec checks it)
        self._filter = None if f.filter == "none" or f.cutoff is None else SOSFilter(
            lowpass_sos(f.filter, f.cutoff, dt, f.order), 6)
        self._bias = np.concatenate([np.asarray(f.bias, float), np.zeros(3)])
        self._sigma_w = np.array([f.noise] * 3 + [f.torque_noise] * 3)
        #: True when the controller is given exactly what the plant senses. The spec
        #: is frozen, so this is decided once, not in every control period.
        self.ideal: bool = spec.ideal
        self.reset()

    def reset(self) -> None:
        """Start a run: fresh random stream, filter and delay line."""
        self.rng = np.random.default_rng([self.seed, _SENSOR_STREAM])
        self._q_prev: np.ndarray | None = None
        self._line: deque = deque(maxlen=self.spec.delay + 1)
        if self._filter is not None:
            self._filter.reset()

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray, w_e: np.ndarray) -> SensorReading:
        """What the controller is given at sample k from the true q, dq (n,) and w_e (6,).

        Call once per sample, in order (k = 0, 1, ...; k names the sample, the
        filters and the delay line keep the past).
        """
        if self.ideal:
            return SensorReading(q, dq, w_e)
        enc, rng = self.spec.encoder, self.rng
        dQ = enc.quantum
        q_m = q.copy() if dQ is None else np.round(q / dQ) * dQ
        if enc.velocity == "finite_difference":
            dq_m = dq.copy() if self._q_prev is None else (q_m - self._q_prev) / self.dt
        else:
            dq_m = dq + enc.velocity_noise * rng.standard_normal(self.n) \
                if enc.velocity_noise else dq.copy()
        self._q_prev = q_m
        w_m = w_e + self._bias
        if self._sigma_w.any():
            w_m = w_m + self._sigma_w * rng.standard_normal(6)
        if self._filter is not None:
            w_m = self._filter(w_m)
        self._line.append(SensorReading(q_m, dq_m, np.array(w_m, dtype=float)))
        return self._line[0]


@dataclass(frozen=True)
class TrueTask:
    """The true task signals of one sample (logged when the sensors are not ideal)."""

    p_world: np.ndarray  # (3,) tool position, m
    x: np.ndarray        # (m,) task coordinates
    dx: np.ndarray       # (m,) task velocity
    e: np.ndarray        # (m,) x_d − x
    de: np.ndarray       # (m,) ẋ_d − ẋ
    f_e: np.ndarray      # (m,) force of the end-effector on the environment, task axes


def true_task(model, task, q: np.ndarray, dq: np.ndarray, w_e: np.ndarray, reference,
              k: int) -> TrueTask:
    """The task signals of the true state q, dq (n,) and wrench w_e (6,) at sample k.

    The controller computes the same from the measured state; the kinematics
    are the model's (a perturbed model's inertia differs, its kinematics do
    not). ``task`` is the :class:`~hybrid_impedance.control.task.TaskSpace`,
    ``reference`` the :class:`~hybrid_impedance.control.task.SampledReference`.
    """
    J = model.tool_jacobian(q)  # also places the tool frame
    T = model.data.oMf[model.tool_id]
    p, R = T.translation.copy(), T.rotation.copy()
    dx = task.project(J) @ dq
    return TrueTask(p, task.coordinates(p, R), dx,
                    task.error(p, R, reference.p[k], reference.R[k]),
                    task.project(reference.v[k]) - dx, task.project(w_e))


def build(spec: SensorSpec, ctx: registry.SensorContext) -> Sensors:
    """The registry's factory of the built-in sensors: ``Sensors(spec, ctx.n, ctx.dt)``."""
    return Sensors(spec, ctx.n, ctx.dt)


#: the package's entry point (group hybrid_impedance.sensors); registered from
#: hybrid_impedance.entry_points as a plug-in's ENTRY is
ENTRY = registry.Entry("standard", SensorSpec, build)
