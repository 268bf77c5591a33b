"""The controller's pieces: what runs on the controller's own model estimate.

The task frame and references' maths (:mod:`.task`), the outer hybrid impedance law
and the inverse-dynamics inner loop (:mod:`.controller`, eq 10–15), the compensators
(:mod:`.compensators`, eq 16–26), the acceleration estimators of ε
(:mod:`.estimators`) and inverse kinematics in task space (:mod:`.ik`). Nothing
here imports an environment, a plant or the simulation: the controller sees only
its estimate and what it is given of the measured state and wrench.
"""

from .compensators import (
    Compensator,
    LearningRule,
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
)
from .controller import (
    ControlOutput,
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
    SingularityDamping,
    TaskInverse,
    task_inverse,
)
from .estimators import (
    AccelerationEstimator,
    AccelerationSpec,
    FilteredDifference,
    FiniteDifference,
    IdealAcceleration,
    KinematicKalman,
    TaskSample,
)
from .ik import check_path_reachable, solve_ik
from .task import SampledReference, TaskSpace, frame_from_normal, pose_trajectory

__all__ = [
    "AccelerationEstimator", "AccelerationSpec", "Compensator", "ControlOutput",
    "FilteredDifference", "FiniteDifference", "HybridImpedanceController", "IdealAcceleration",
    "ImpedanceGains", "KinematicKalman", "LearningRule", "NetworkWeights", "NeuralCompensator",
    "NoCompensator", "NullspaceGains", "SampledReference", "SingularityDamping", "TaskInverse",
    "TaskSample", "TaskSpace", "check_path_reachable", "frame_from_normal", "pose_trajectory",
    "solve_ik", "task_inverse",
]
