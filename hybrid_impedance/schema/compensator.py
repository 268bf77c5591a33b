"""The compensator's section: none, the network, or a baseline (observers, TDE, adaptive, ...).

Every built-in's entry of :data:`~hybrid_impedance.registry.COMPENSATORS` is
here, beside its section type and factory (``NONE_ENTRY``, ..., ``ESO_ENTRY``: the
package's entry points, registered from ``hybrid_impedance.entry_points``; the
compensators themselves are one file each in
:mod:`hybrid_impedance.control.compensators`); another package's compensator is a
section type of its own (``compensator.type: <its name>``), chosen from the registry.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_serializer, model_validator

from ..control.compensators import (
    AdaptiveInverseDynamics,
    Compensator,
    DisturbanceObserver,
    ExtendedStateObserver,
    ForceIntegral,
    IdentifiedModel,
    LearningRule,
    MomentumObserverCompensator,
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
    OfflineFit,
    RBFCompensator,
    TimeDelayEstimation,
)
from ..errors import ConfigError, ParameterError
from ..registry import COMPENSATORS, CompensatorContext, Entry
from .base import Int, KeyedValueError, Num, PosFloat, Seed, Spec, omit_defaults

# the entries (*_ENTRY) are the package's entry points, not the schema's names
__all__ = ["AdaptiveSpec", "CompensatorSpec", "DisturbanceObserverSpec",
           "ESOSpec", "ForceIntegralSpec", "IdentifiedSpec", "MomentumObserverSpec", "NetworkInit",
           "NeuralNetwork", "NoCompensation", "RBFSpec", "TimeDelaySpec"]


class NoCompensation(Spec):
    """Φ = 0: the plain hybrid impedance controller."""

    _key: ClassVar[str] = "compensator"
    type: Literal["none"] = "none"


class NetworkInit(Spec):
    """The network's initial weights.

    ``offline`` (trained on a run without compensation), ``random`` (seeded), or
    ``file`` (an .npz written by an earlier run).
    """

    _key: ClassVar[str] = "compensator.init"
    method: Literal["offline", "random", "file"] = "offline"
    epochs: Annotated[Int, Field(ge=1)] = 20
    seed: Seed | None = None  # None: the case's top-level ``seed``
    scale: PosFloat = 0.1
    file: str | None = None

    @model_validator(mode="after")
    def _file(self) -> NetworkInit:
        if self.method == "file" and not self.file:
            raise KeyedValueError("file", "init 'file' needs 'file: path/to/weights.npz'")
        return self


_INIT_KEYS = ("epochs", "seed", "scale", "file")


class NeuralNetwork(Spec):
    """The paper's network (§4.2) with backpropagation on ε (eq 22–26).

    ``NeuralNetwork(hidden, eta, alpha, init="offline", epochs=20, seed=None,
    scale=0.1, file=None)``: the initial-weights keywords may be given flat
    (as here) or as ``init=NetworkInit(...)`` (the YAML ``compensator.init``).

    Attributes:
        hidden: log-sigmoid neurons.
        eta, alpha: learning rate η and momentum α.
        init: ``offline`` (trained on the uncompensated run of the same
            experiment, ``epochs`` passes), ``random`` (seeded, σ = ``scale``)
            or ``file`` (an ``.npz`` written by an earlier run).
        learning: the on-line update rule (default the paper's backpropagation;
            :class:`~hybrid_impedance.control.compensators.LearningRule` for the bounded
            ones; YAML ``compensator.learning``).
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["nn"] = "nn"
    hidden: Annotated[Int, Field(ge=1)] = 10
    eta: PosFloat = 0.08
    alpha: Annotated[Num, Field(ge=0, lt=1)] = 0.8
    init: NetworkInit = NetworkInit()
    learning: LearningRule = LearningRule()

    @model_validator(mode="after")
    def _leakage(self) -> NeuralNetwork:
        try:
            self.learning.check_leakage(self.eta, self.alpha)
        except ParameterError as exc:
            raise KeyedValueError(f"learning.{exc.key}", exc.message) from None
        return self

    @model_serializer(mode="wrap")
    def _omit_default_learning(self, handler: Any) -> Any:
        return omit_defaults(handler(self), self, "learning")  # the paper's rule: as before

    @model_validator(mode="before")
    @classmethod
    def _flat_init(cls, data: Any) -> Any:
        if isinstance(data, dict) and (isinstance(data.get("init"), str)
                                       or any(k in data for k in _INIT_KEYS)):
            data = dict(data)
            init = {k: data.pop(k) for k in _INIT_KEYS if k in data}
            if isinstance(data.get("init"), str):
                init["method"] = data["init"]
            data["init"] = init
        return data

    def seed_in(self, case_seed: int) -> int:
        """The seed of the network's random numbers: ``init.seed``, else the case's."""
        return case_seed if self.init.seed is None else self.init.seed

    def drawn_seed(self, case_seed: int) -> int | None:
        """The seed the run record names (``metrics.json``): :meth:`seed_in`; None from a file."""
        return None if self.init.method == "file" else self.seed_in(case_seed)


def default_type(v: Any) -> Any:
    """``compensator`` without a ``type`` is ``none``.

    The network's keys beside ``type: none`` are ignored (configs resolved
    before this release carry them).
    """
    if not isinstance(v, dict):
        return v
    v = dict(v, type=v.get("type", "none"))
    if v["type"] == "none":
        v = {k: x for k, x in v.items() if k not in ("hidden", "eta", "alpha", "init")}
    return v


class MomentumObserverSpec(Spec):
    """The generalized-momentum observer (De Luca & Mattone 2003), fed back as −r.

    Attributes:
        gain: K_O, the observer's bandwidth, 1/s: r follows the joint-torque model
            error as a first-order lag e^{−K_O t}.
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["momentum_observer"] = "momentum_observer"
    gain: PosFloat = 50.0


class DisturbanceObserverSpec(Spec):
    """The nonlinear disturbance observer of Chen, Ballance, Gawthrop & O'Reilly (2000).

    Attributes:
        bandwidth: ω_o, rad/s: c = ω_o λ_max(M̂(q_0)), so that L = c M̂⁻¹ decays at
            ω_o along the arm's heaviest direction at the start.
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["disturbance_observer"] = "disturbance_observer"
    bandwidth: PosFloat = 50.0


class TimeDelaySpec(Spec):
    """Time-delay estimation (Youcef-Toumi & Ito 1990): the last sample's unknown dynamics.

    No gain: L is the control period, M̄ the estimate's M̂(q); q̈(t − L) goes
    through the case's acceleration estimator, the one ε uses (with ideal sensors
    the finite difference of the measured joint velocity).
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["time_delay"] = "time_delay"


class AdaptiveSpec(Spec):
    """Adaptive inverse dynamics on the estimate's inertial parameters (Craig, Hsu & Sastry 1987).

    Attributes:
        gamma: the adaptation gain γ (dimensionless: a natural-gradient step on the
            pseudo-inertias, which keeps every body physically consistent).
        friction: also adapt viscous and Coulomb joint friction (the plant has friction
            the estimate does not know).
        gamma_f: the friction coefficients' gain, 1/s.
        smoothing_velocity: the Coulomb term's tanh velocity scale, rad/s.
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["adaptive"] = "adaptive"
    gamma: PosFloat = 0.05
    friction: bool = False
    gamma_f: PosFloat = 100.0
    smoothing_velocity: PosFloat = 0.01


class RBFSpec(Spec):
    """A radial-basis network on the filtered tracking error with e-modification (Lewis et al.).

    Attributes:
        per_axis: Gaussian centres per task axis (a grid of per_axis^m).
        half_width: the grid's half-width about the start x_0, m (rad on rotational axes).
        phi_max: Φ_max of the gain rule, m/s² (the e-modification bounds ‖Φ‖ by it).
        rate: λ, s⁻²: the learning gain γ = λ / φ_max².
        output: ``phi`` (a task acceleration added to ẍ_t) or ``tau`` (a joint torque).
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["rbf"] = "rbf"
    per_axis: Annotated[Int, Field(ge=2)] = 3
    half_width: PosFloat = 0.1
    phi_max: PosFloat = 20.0
    rate: PosFloat = 200.0
    output: Literal["phi", "tau"] = "phi"


class IdentifiedSpec(Spec):
    """Least-squares identification on the rehearsal, used as the inner loop's model.

    Inertial parameters through ``pin.computeJointTorqueRegressor`` (base parameters
    by QR with column pivoting) plus viscous and Coulomb friction columns,
    identified on the case's rehearsal (``rehearsal.mode``); then
    τ_c = Y(q, q̇, q̈_cmd)(π̂ − π̂_0) + Y_f θ̂_f.

    Attributes:
        friction: identify viscous and Coulomb joint friction too.
        smoothing_velocity: the Coulomb columns' tanh velocity scale, rad/s (None: the
            one of 0.003 … 0.3 rad/s whose fit leaves the least residual).
        rank_tolerance: a parameter combination is identified when its pivot is at
            least this fraction of the largest (columns scaled by each parameter's size).
        ridge: N·m: a combination whose 100 % change moves the rehearsal's RMS torque
            by less than about this stays near its nominal value (0: none).
        cutoff: Hz, zero-phase low-pass of the rehearsal's q̇ and τ before the
            acceleration is differenced (None: unfiltered).
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["identified"] = "identified"
    friction: bool = True
    smoothing_velocity: PosFloat | None = None
    rank_tolerance: Annotated[Num, Field(gt=0, lt=1)] = 1e-6
    ridge: Annotated[Num, Field(ge=0, allow_inf_nan=False)] = 0.01
    cutoff: PosFloat | None = 50.0


class ESOSpec(Spec):
    """An extended-state observer per task axis (Gao 2003): Φ = −f̂, no model.

    Attributes:
        bandwidth: ω_o, rad/s: the observer error's double pole (sampled exactly).
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["eso"] = "eso"
    bandwidth: PosFloat = 50.0


class ForceIntegralSpec(Spec):
    """Integral action on the force error in the force subspace, no model (a control).

    Φ_f = (K_I / M_d) ∫ (f_d − f_e) dt on force axes, clamped so that K_I |∫| ≤ limit.

    Attributes:
        fraction: the gain rule K_I = fraction · B_d / M_d (the Routh bound is B_d / M_d).
        gain: K_I, 1/s, on every force axis instead of the rule (None: the rule).
        limit: bound of the integral force, N (N·m on rotational axes): the anti-windup.
    """

    _key: ClassVar[str] = "compensator"
    type: Literal["force_integral"] = "force_integral"
    fraction: Annotated[Num, Field(gt=0, lt=1)] = 0.5
    gain: PosFloat | None = None
    limit: PosFloat = 50.0


#: The ``compensator`` section: any registered compensator's spec (chosen by ``type``).
CompensatorSpec = Annotated[NoCompensation | NeuralNetwork | Spec, COMPENSATORS.choice()]


def load_weights(spec: NeuralNetwork, m: int) -> NetworkWeights:
    """The weights file of a network with ``init.method: file``, checked against m and hidden.

    Raises:
        ConfigError: on ``compensator.init.file``: missing, unreadable, wrong shapes.
    """
    try:
        return NetworkWeights.load(spec.init.file or "", m=m, hidden=spec.hidden)
    except ParameterError as exc:
        raise ConfigError("compensator.init.file", exc.message) from None


def _network(spec: NeuralNetwork, ctx: CompensatorContext) -> Compensator:
    """The paper's network: 3m inputs, m outputs, its initial weights per ``init``.

    ``offline``: random weights, then the paper's pattern learning at the
    rehearsal (:meth:`NeuralCompensator.rehearse`, on the uncompensated run; there
    Φ = 0, so ε = Ψ), its shuffles drawn from the generator that drew the weights.
    """
    rng = np.random.default_rng(spec.seed_in(ctx.seed))
    if spec.init.method == "file":
        return NeuralCompensator(load_weights(spec, ctx.m), spec.eta, spec.alpha, spec.learning)
    nn = NeuralCompensator(NetworkWeights.random(ctx.m, spec.hidden, rng, spec.init.scale),
                           spec.eta, spec.alpha, spec.learning)
    if spec.init.method == "offline":
        nn.offline = OfflineFit(spec.init.epochs, rng)
    return nn


def _none(spec: NoCompensation, ctx: CompensatorContext) -> Compensator:
    return NoCompensator(ctx.m)


def _momentum_observer(spec: MomentumObserverSpec, ctx: CompensatorContext) -> Compensator:
    return MomentumObserverCompensator(spec.gain)


def _disturbance_observer(spec: DisturbanceObserverSpec, ctx: CompensatorContext) -> Compensator:
    return DisturbanceObserver(spec.bandwidth)


def _time_delay(spec: TimeDelaySpec, ctx: CompensatorContext) -> Compensator:
    # q̈(t − L) through the case's estimator, ε's (issue 26: one estimate of the acceleration)
    return TimeDelayEstimation(ctx.acceleration() if ctx.acceleration is not None else None)


def _adaptive(spec: AdaptiveSpec, ctx: CompensatorContext) -> Compensator:
    return AdaptiveInverseDynamics(spec.gamma, spec.friction, spec.smoothing_velocity,
                                   spec.gamma_f)


def _rbf(spec: RBFSpec, ctx: CompensatorContext) -> Compensator:
    return RBFCompensator(spec.per_axis, spec.half_width, spec.phi_max, spec.rate,
                          output=spec.output)


def _identified(spec: IdentifiedSpec, ctx: CompensatorContext) -> Compensator:
    return IdentifiedModel(spec.friction, spec.smoothing_velocity, spec.rank_tolerance,
                           spec.ridge, spec.cutoff)


def _force_integral(spec: ForceIntegralSpec, ctx: CompensatorContext) -> Compensator:
    return ForceIntegral(spec.fraction, spec.gain, spec.limit)


def _eso(spec: ESOSpec, ctx: CompensatorContext) -> Compensator:
    return ExtendedStateObserver(spec.bandwidth)


# The package's entry points (group hybrid_impedance.compensators), each beside its section
# type and factory; registered from hybrid_impedance.entry_points, in this order, as a
# plug-in's ENTRY is.
NONE_ENTRY = Entry("none", NoCompensation, _none)
NN_ENTRY = Entry("nn", NeuralNetwork, _network)
MOMENTUM_OBSERVER_ENTRY = Entry("momentum_observer", MomentumObserverSpec, _momentum_observer)
DISTURBANCE_OBSERVER_ENTRY = Entry("disturbance_observer", DisturbanceObserverSpec,
                                   _disturbance_observer)
TIME_DELAY_ENTRY = Entry("time_delay", TimeDelaySpec, _time_delay)
ADAPTIVE_ENTRY = Entry("adaptive", AdaptiveSpec, _adaptive)
RBF_ENTRY = Entry("rbf", RBFSpec, _rbf)
IDENTIFIED_ENTRY = Entry("identified", IdentifiedSpec, _identified)
FORCE_INTEGRAL_ENTRY = Entry("force_integral", ForceIntegralSpec, _force_integral)
ESO_ENTRY = Entry("eso", ESOSpec, _eso)
