"""An experiment built and run: a :class:`~hybrid_impedance.spec.Case` in, results out.

:mod:`.build` turns a case into a :class:`Scenario` (the one builder), :mod:`.run`
runs scenarios and cases (the shared uncompensated baseline, the network's
off-line fit), :mod:`.api` is the keyword front door for Python
(:class:`ContactExperiment`).
"""

from .api import ContactExperiment
from .build import Scenario, build_scenario, load_robot
from .run import (
    CaseRun,
    ExperimentRun,
    load_weights,
    make_compensator,
    output_writers,
    prepare_experiment,
    run_case,
    run_experiment,
    run_scenario,
    write_run_folder,
)

__all__ = ["CaseRun", "ContactExperiment", "ExperimentRun", "Scenario", "build_scenario",
           "load_robot", "load_weights", "make_compensator", "prepare_experiment", "run_case",
           "run_experiment", "run_scenario", "output_writers", "write_run_folder"]
