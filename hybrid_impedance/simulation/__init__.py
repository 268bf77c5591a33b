"""The closed loop: a plant advanced under held torque, the controller sampled.

:mod:`.loop` runs it (:func:`simulate`), the only place where the controller
meets a plant and its environment; :mod:`.limits` checks the state and the
command every cycle, :mod:`.sensors` stands between the plant and the
controller, :mod:`.events` reads what happened from the logs, :mod:`.metrics`
scores a run. Importing this package loads neither matplotlib nor meshcat.
"""

from .events import Event
from .limits import JointLimits, Limits
from .loop import SimulationResult, simulate
from .metrics import compute_metrics, posture_metrics
from .payload import ScheduledPayload
from .sensors import EncoderSpec, ForceSensorSpec, Sensor, Sensors, SensorSpec

__all__ = ["EncoderSpec", "Event", "ForceSensorSpec", "JointLimits", "Limits",
           "ScheduledPayload", "Sensor", "Sensors", "SensorSpec", "SimulationResult",
           "compute_metrics", "posture_metrics", "simulate"]
