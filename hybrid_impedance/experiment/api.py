"""The API's experiment: a :class:`~hybrid_impedance.schema.Case` given as Python objects, run.

:class:`ContactExperiment` takes the sections of a case as keywords (the
schema's own types, ``hi.Task(...)``, ``hi.Wall(...)``, ``hi.Simulation(...)``,
or live objects where a section admits one) and validates them into one
:class:`~hybrid_impedance.schema.Case`; the builder and the saved config read
only that case. docs/api.md has a complete example.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ..control.compensators import NoCompensator
from ..errors import ConfigError
from ..robot.model import RobotModel
from ..schema import Case, Experiment, NoCompensation, Robot
from ..schema.base import Spec
from ..simulation.loop import SimulationResult
from .build import load_robot
from .rehearsal import rehearsal_case
from .run import BuiltCase, CaseRun, CompensatorChoice, ExperimentRun, build_case, run_built_case


class ContactExperiment:
    """An arm pressing on a surface under hybrid impedance control: one case and its runs.

    ``ContactExperiment(robot=..., wall=..., task=..., simulation=..., ...)``
    takes the sections of a :class:`~hybrid_impedance.schema.Case` as keywords,
    by their config names (``name`` defaults to ``"experiment"``; ``robot``
    may be a loaded :class:`RobotModel`, taken as ``Robot.of(model)``, which
    has no friction); ``ContactExperiment(case)`` takes a case as it is. The
    case is validated here, each error at its key.

    Attributes:
        case: the validated case (the builder's and the saved config's only input).
    """

    def __init__(self, case: Case | None = None, /, **sections: Any):
        if case is None:
            if isinstance(sections.get("robot"), RobotModel):
                sections["robot"] = Robot.of(sections["robot"])
            case = Case(**{"name": "experiment", **sections})
        elif sections or not isinstance(case, Case):
            raise TypeError("ContactExperiment takes a Case or its sections as keywords")
        self.case = case
        self._built: BuiltCase | None = None
        self._baseline: SimulationResult | None = None
        self._rehearsal: SimulationResult | None = None

    @property
    def name(self) -> str:
        """The run-folder name (``case.name``)."""
        return self.case.name

    @property
    def robot(self) -> RobotModel:
        """The true arm, loaded (once)."""
        return load_robot(self.case.robot)

    def replace(self, **sections: Any) -> ContactExperiment:
        """A new experiment with these sections changed (validated; nothing is shared)."""
        return ContactExperiment(**{**dict(self.case), **sections})

    # ---- the schema

    def spec(self, cases: Mapping[str, CompensatorChoice],
             compare: Mapping | None = None) -> Experiment | None:
        """The equivalent ``hic-run`` experiment, or None when a part has no YAML form.

        None when the case has a live object (:attr:`Case.serialisable`) or a
        compensator is an instance rather than a section.
        """
        specs = {n: c for n, c in cases.items() if isinstance(c, Spec)}
        if not self.case.serialisable or len(specs) < len(cases):
            return None
        base = self.case.model_copy(update={"compensator": NoCompensation()})
        return Experiment(
            name=self.name, base=base, compare={k: dict(v) for k, v in (compare or {}).items()},
            cases={n: base.model_copy(update={"name": n, "compensator": c})
                   for n, c in specs.items()},
            overrides={n: {"compensator": c.model_dump(mode="json")} for n, c in specs.items()})

    # ---- building and running

    def built(self) -> BuiltCase:
        """The checked :class:`BuiltCase` (built once, then cached).

        Raises:
            ConfigError: inconsistent sizes or settings (named).
            ReachabilityError: the start pose cannot be reached from the seed.
            TaskError: the start pose is not on the wall.
        """
        if self._built is None:
            self._built = build_case(self.case)
        return self._built

    def baseline(self) -> SimulationResult:
        """The run without compensation (cached; the off-line network trains on it)."""
        if self._baseline is None:
            self._baseline = self.built().run(NoCompensator(self.built().task.m))
        return self._baseline

    def rehearsal(self) -> SimulationResult:
        """The run an off-line fit or identification is given (cached; ``case.rehearsal``).

        ``paper``: :meth:`baseline`; ``fair``: the uncompensated run of the
        rehearsal's other reference and seed on the same plant.
        """
        if not self.case.rehearsal.fair:
            return self.baseline()
        if self._rehearsal is None:
            sc = build_case(rehearsal_case(self.case))
            self._rehearsal = sc.run(NoCompensator(sc.task.m))
        return self._rehearsal

    def run(self, compensator: CompensatorChoice | None = None, *, name: str = "case",
            baseline: Callable[[], SimulationResult] | None = None) -> CaseRun:
        """Run one case.

        Args:
            compensator: a compensator section (:class:`NoCompensation`, the
                default, :class:`~hybrid_impedance.schema.NeuralNetwork`, a
                plug-in's) or any :class:`Compensator` instance (reset at the start).
            name: case name.
            baseline: returns the uncompensated run to reuse (default:
                :meth:`baseline`).
        """
        spec = NoCompensation() if compensator is None else compensator
        rehearsal = baseline if baseline is not None and not self.case.rehearsal.fair \
            else self.rehearsal
        return run_built_case(self.built(), spec, name, baseline or self.baseline,
                            self.case.seed, rehearsal=rehearsal, mode=self.case.rehearsal.mode)

    def run_cases(self, cases: Mapping[str, CompensatorChoice], *,
                  compare: Mapping[str, Mapping[str, float]] | None = None) -> ExperimentRun:
        """Run several compensators on this experiment, in order.

        The uncompensated run is simulated once and shared (it is the
        without-compensation case and the off-line network's training data).

        Args:
            cases: case name → compensator.
            compare: reference numbers printed beside the results.
        """
        if not cases:
            raise ConfigError("cases", "no case to run")
        runs = {name: self.run(spec, name=name) for name, spec in cases.items()}
        return ExperimentRun(self.name, runs, self.spec(cases, compare), dict(compare or {}))
