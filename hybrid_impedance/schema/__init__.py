"""The experiment schema: one set of types for the YAML config and the Python API.

A :class:`Case` is everything one simulation needs, in the layout of a
``hic-run`` config file; an :class:`Experiment` is a config file (a base
case, named cases, reference numbers). The sections are the API's own types,
so YAML is validated into exactly the objects a Python user builds, and a run
is saved by dumping them. A section may hold a live object instead (a loaded
estimate model, any environment or reference): such a case runs but has no
YAML form (:attr:`Case.serialisable`). The sections that are choices (wall,
plant, compensator, sensors, the acceleration estimator) validate through
:mod:`hybrid_impedance.registry`, so another package's entry is a valid
section with its own options. docs/design.md argues the choice;
CONTRIBUTING.md says how to add a section (one type, one field on ``Case``).

One module per part of a config file, every name importable from here:
:mod:`.plant` (``robot``, ``estimate``, ``wall``, ``plant``, ``payload``), :mod:`.task`
(``task``, its axes, gains and posture impedance), :mod:`.compensator`
(``compensator``), :mod:`.case` (``simulation``, the :class:`Case` that holds
them all, and the :class:`Experiment`, a config file).
"""

from .base import Spec, per_axis
from .case import MAX_SUBSTEPS, Case, Experiment, Simulation
from .compensator import (
    AdaptiveSpec,
    CompensatorSpec,
    DisturbanceObserverSpec,
    ESOSpec,
    ForceIntegralSpec,
    IdentifiedSpec,
    MomentumObserverSpec,
    NetworkInit,
    NeuralNetwork,
    NoCompensation,
    RBFSpec,
    TimeDelaySpec,
)
from .controller import ControllerSpec
from .plant import FrankaPlantChoice, Payload, Perturbation, PlantChoice, Robot, Scale, Wall
from .references import Line, Pose, Ramp, Start
from .rehearsal import Rehearsal
from .task import Frame, Nullspace, Task

__all__ = ["MAX_SUBSTEPS", "AdaptiveSpec", "Case", "CompensatorSpec", "ControllerSpec",
           "DisturbanceObserverSpec", "ESOSpec", "ForceIntegralSpec", "FrankaPlantChoice",
           "IdentifiedSpec", "MomentumObserverSpec", "RBFSpec", "TimeDelaySpec", "Experiment",
           "Frame", "Line",
           "NetworkInit", "NeuralNetwork", "NoCompensation", "Nullspace", "Payload", "Perturbation",
           "PlantChoice", "Pose", "Ramp", "Rehearsal", "Robot", "Scale", "Simulation", "Spec",
           "Start", "Task", "Wall", "per_axis"]
