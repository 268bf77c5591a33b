"""Compensators of the controller's model error, one file each behind one interface.

* :mod:`.base`: the protocol (:class:`Compensator`: reset, a per-sample step on
  :class:`CompensatorInput` returning :class:`CompensatorOutput`, an optional
  :class:`CompiledForm`; :class:`TargetCompensator`, the paper's form) and ``none``
  (:class:`NoCompensator`).
* :mod:`.network`: ``nn``, the paper's network (eq 16–26) and its bounded rules.
* :mod:`.momentum_observer`: ``momentum_observer`` (De Luca & Mattone 2003).
* :mod:`.disturbance_observer`: ``disturbance_observer`` (Chen et al. 2000).
* :mod:`.time_delay`: ``time_delay`` (Youcef-Toumi & Ito 1990).
* :mod:`.adaptive`: ``adaptive`` (Craig, Hsu & Sastry 1987).
* :mod:`.rbf`: ``rbf`` (Lewis, Jagannathan & Yeşildirek 1999).
* :mod:`.identified`: ``identified`` (least squares on the joint torque regressor,
  fitted on the rehearsal; Atkeson, An & Hollerbach 1986, Gautier 1991).
* :mod:`.force_integral`: ``force_integral`` (integral action on the force error; a control).
* :mod:`.eso`: ``eso`` (an extended-state observer per task axis, Gao 2003; no model).

Their equations, sources and gain rules are in each module and in
``docs/compensators.md``; their config sections in :mod:`hybrid_impedance.schema.compensator`.
"""

from .adaptive import AdaptiveInverseDynamics
from .base import (
    Compensator,
    CompensatorInput,
    CompensatorOutput,
    CompileContext,
    CompiledForm,
    NoCompensator,
    RehearsalData,
    RehearsalOutcome,
    StepCompensator,
    TargetCompensator,
    python_reference,
)
from .disturbance_observer import DisturbanceObserver
from .eso import ExtendedStateObserver
from .force_integral import ForceIntegral
from .identified import IdentifiedModel
from .learning import LEARNING_RULES, LearningRule, leakage_gain
from .momentum_observer import MomentumObserver, MomentumObserverCompensator
from .network import NetworkWeights, NeuralCompensator, OfflineFit
from .rbf import RBFCompensator
from .time_delay import TimeDelayEstimation

__all__ = ["LEARNING_RULES", "AdaptiveInverseDynamics", "CompileContext", "CompiledForm",
           "Compensator", "CompensatorInput", "CompensatorOutput", "DisturbanceObserver",
           "ExtendedStateObserver", "ForceIntegral", "IdentifiedModel", "LearningRule",
           "MomentumObserver", "MomentumObserverCompensator", "NetworkWeights",
           "NeuralCompensator", "NoCompensator", "OfflineFit", "RBFCompensator",
           "RehearsalData", "RehearsalOutcome", "StepCompensator", "TargetCompensator",
           "TimeDelayEstimation", "leakage_gain", "python_reference"]
