"""An experiment built and run: a :class:`~hybrid_impedance.schema.Case` in, results out.

:mod:`.build` turns a case into a :class:`BuiltCase` (the one builder), :mod:`.run`
runs built cases (the shared uncompensated baseline, the rehearsal an off-line fit or
identification is given: :mod:`.rehearsal`), :mod:`.api` is the keyword front door for
Python (:class:`ContactExperiment`), :mod:`.run_folder` writes a run's folder,
:mod:`.franka` runs a case on an FR3 and :mod:`.starter` writes a new arm's config
(``hic-init``).
"""

from ..schema.compensator import load_weights
from .api import ContactExperiment
from .build import BuiltCase, build_case, load_robot
from .rehearsal import rehearsal_case, rehearsal_data
from .run import (
    CaseRun,
    ExperimentRun,
    build_compensator,
    make_compensator,
    output_writers,
    prepare_experiment,
    run_built_case,
    run_case,
    run_experiment,
    write_run_folder,
)

__all__ = ["CaseRun", "ContactExperiment", "ExperimentRun", "BuiltCase", "build_compensator",
           "build_case", "load_robot", "load_weights", "make_compensator",
           "prepare_experiment", "rehearsal_case", "rehearsal_data", "run_case",
           "run_experiment", "run_built_case", "output_writers", "write_run_folder"]
