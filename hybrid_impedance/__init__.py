"""hybrid-impedance: hybrid impedance control of URDF arms with neural-network compensation.

Data flows one way: URDF → :mod:`model` → controller pieces (:mod:`task`,
:mod:`controller`, :mod:`compensators`) → :mod:`simulation` (which alone couples
the arm to an :mod:`environment`) → results (:mod:`metrics`, :mod:`results`) →
figures and visualization (opt-in, never imported by the simulation).

:mod:`api` ties them together for use from Python (see ``docs/api.md``); its
names are re-exported here::

    import hybrid_impedance as hi
    arm = hi.load_urdf("my_arm.urdf", "tool")
"""

__version__ = "0.1.0"

from .api import (  # noqa: E402
    CaseRun,
    ContactExperiment,
    ExperimentRun,
    ForceReference,
    Hold,
    HybridTask,
    Line,
    NeuralNetwork,
    NoCompensation,
    Nullspace,
    Perturbation,
    Pose,
    PoseReference,
    Ramp,
    Scenario,
    check_integration_step,
)
from .compensators import (  # noqa: E402
    Compensator,
    LearningRule,
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
)
from .controller import SingularityDamping  # noqa: E402
from .environment import Environment, FreeSpace, MillsLockhorstWall  # noqa: E402
from .errors import HybridImpedanceError, SimulationFault  # noqa: E402
from .estimators import AccelerationSpec  # noqa: E402
from .limits import JointLimits, Limits  # noqa: E402
from .model import Friction, RobotModel, example_robot_data_dir, example_robot_data_path, load_urdf  # noqa: E402
from .results import write_run_folder  # noqa: E402
from .sensors import EncoderSpec, ForceSensorSpec, SensorSpec  # noqa: E402

__all__ = [
    "AccelerationSpec", "EncoderSpec", "ForceSensorSpec", "SensorSpec",
    "CaseRun", "Compensator", "ContactExperiment", "Environment", "ExperimentRun",
    "ForceReference", "FreeSpace", "Friction", "Hold", "HybridImpedanceError", "HybridTask",
    "JointLimits", "LearningRule", "Limits", "Line", "MillsLockhorstWall", "NetworkWeights",
    "NeuralCompensator",
    "NeuralNetwork",
    "NoCompensation", "NoCompensator", "Nullspace", "Perturbation", "Pose", "PoseReference",
    "Ramp", "RobotModel", "Scenario", "SimulationFault", "SingularityDamping",
    "check_integration_step",
    "example_robot_data_dir", "example_robot_data_path", "load_urdf", "write_run_folder",
]
