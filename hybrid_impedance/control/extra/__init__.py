"""Per-sample model-error compensators (issue 19), to move into ``control/compensators/``.

Each one is a :class:`~.base.StepCompensator`: ``reset(inp)`` at the first
sample, then ``step(inp)`` at every sample, returning a task acceleration Φ
and/or a joint torque. See ``docs/compensators.md``.
"""

from .adaptive import AdaptiveInverseDynamics
from .base import CompensatorInput, CompensatorOutput, NoStepCompensator, StepCompensator
from .disturbance_observer import DisturbanceObserver
from .momentum_observer import MomentumObserver, MomentumObserverCompensator
from .rbf import RBFCompensator
from .time_delay import TimeDelayEstimation

__all__ = ["AdaptiveInverseDynamics", "CompensatorInput", "CompensatorOutput",
           "DisturbanceObserver", "MomentumObserver", "MomentumObserverCompensator",
           "NoStepCompensator", "RBFCompensator", "StepCompensator",
           "TimeDelayEstimation"]
