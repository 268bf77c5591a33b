"""hybrid-impedance: hybrid impedance control of URDF arms with neural-network compensation.

Data flows one way: a URDF → :mod:`.robot` (``urdf`` reads it, ``model`` computes M,
C q̇ + g, J) → the controller's pieces in :mod:`.control` (``task``, ``controller``,
``compensators``, ``estimators``, ``filters``, ``ik``, ``passivity``) → :mod:`.simulation`
(the one loop, which alone couples the controller to a plant of :mod:`.plants` and what it
touches; sensors, limits, events, ``metrics``) → a run folder
(:mod:`.experiment.run_folder`) → :mod:`.viz` (figures, scene, HTML, live view; opt-in,
never imported by the simulation). The equations of the hot path are compiled once in
:mod:`.kernels`.

:mod:`.schema` is the one schema of an experiment (YAML and Python alike, and the files
it is read from), :mod:`.experiment` builds and runs it (``ContactExperiment`` takes a
case's sections as keywords; ``experiment.starter`` writes a new arm's config),
:mod:`.studies` runs many of them and analyses them (``studies.sweep``, the compensator
benchmark ``studies.bench``, the stability map) and :mod:`.cli` holds every command.
:mod:`.registry` names the choices a config can make, built-in and plug-in (see
``docs/api.md``); :mod:`.files` writes every file atomically; the rooms and what each
may import are docs/design.md's layer table. The public names are re-exported here::

    import hybrid_impedance as hi
    arm = hi.load_urdf("my_arm.urdf", "tool")
"""

# every built-in registers from the package's own entry points (entry_points.BUILTINS, the
# list pyproject.toml's entry points mirror), before any look-up: importing the package
# registers them all, then a registry's first look-up loads the plug-ins
from . import entry_points as _entry_points  # noqa: E402, F401
from ._version import __version__ as __version__  # noqa: E402  (the one place it is written)
from .control.compensators import (  # noqa: E402
    Compensator,
    CompensatorInput,
    CompensatorOutput,
    LearningRule,
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
    StepCompensator,
    TargetCompensator,
)
from .control.controller import SingularityDamping  # noqa: E402
from .control.estimators import AccelerationEstimator, AccelerationSpec, TaskSample  # noqa: E402
from .errors import HybridImpedanceError, SimulationFault  # noqa: E402
from .experiment.api import ContactExperiment  # noqa: E402
from .experiment.run import BuiltCase, CaseRun, ExperimentRun, write_run_folder  # noqa: E402
from .plants import (  # noqa: E402
    Measurement,
    MujocoOptions,
    PinocchioPlant,
    Plant,
    PlantStep,
    check_integration_step,
)
from .plants.environments import Environment, FreeSpace, KelvinVoigtWall, MillsLockhorstWall  # noqa: E402
from .registry import Entry  # noqa: E402
from .robot.model import Friction, RobotModel  # noqa: E402
from .robot.urdf import example_robot_data_dir, example_robot_data_path, load_urdf  # noqa: E402
from .schema import (
    AdaptiveSpec,
    Case,
    DisturbanceObserverSpec,
    Frame,
    MomentumObserverSpec,
    NetworkInit,
    NeuralNetwork,
    NoCompensation,
    Nullspace,
    Payload,
    Perturbation,
    PlantChoice,
    RBFSpec,
    Robot,
    Simulation,
    Spec,
    Task,
    TimeDelaySpec,
    Wall,
)
from .schema.references import ForceReference, Line, Pose, PoseReference, Ramp, Start  # noqa: E402
from .simulation.limits import JointLimits, Limits  # noqa: E402
from .simulation.sensors import (  # noqa: E402
    EncoderSpec,
    ForceSensorSpec,
    Sensor,
    SensorReading,
    Sensors,
    SensorSpec,
)

# the benchmark's scenarios register in registry.SCENARIOS from their own modules, as the
# other registries' built-ins do from schema/, control/ and simulation/ (imported here too):
# importing the package registers every built-in before any look-up
from .studies.bench import scenarios as _bench_scenarios  # noqa: E402, F401

__all__ = [
    "AccelerationEstimator", "AccelerationSpec", "EncoderSpec", "ForceSensorSpec", "Sensor",
    "SensorReading", "Sensors", "SensorSpec", "TaskSample",
    "Case", "CaseRun", "Compensator", "CompensatorInput", "CompensatorOutput",
    "ContactExperiment", "Entry", "Environment",
    "ExperimentRun", "ForceReference", "Frame", "FreeSpace", "Friction",
    "HybridImpedanceError", "JointLimits", "KelvinVoigtWall", "LearningRule", "Limits", "Line",
    "Measurement", "MillsLockhorstWall", "MujocoOptions", "NetworkInit", "NetworkWeights",
    "NeuralCompensator", "NeuralNetwork", "NoCompensation", "NoCompensator", "Nullspace",
    "Payload", "Perturbation", "PlantChoice", "Pose", "PoseReference", "PinocchioPlant", "Plant",
    "PlantStep", "Ramp", "Robot", "RobotModel", "BuiltCase", "Simulation", "SimulationFault",
    "SingularityDamping", "Spec", "Start", "StepCompensator", "TargetCompensator", "Task",
    "Wall",
    "AdaptiveSpec", "DisturbanceObserverSpec", "MomentumObserverSpec", "RBFSpec", "TimeDelaySpec",
    "check_integration_step",
    "example_robot_data_dir", "example_robot_data_path", "load_urdf", "write_run_folder",
]
