"""One contact experiment: a :class:`~hybrid_impedance.schema.Case` run and saved.

``hic-run`` and the Python API meet here. A YAML case is already a
:class:`~hybrid_impedance.schema.Case`; :class:`ContactExperiment` (the API's
keyword form) validates one from the same sections. A compensator section is
built by its registered factory (:data:`~hybrid_impedance.registry.COMPENSATORS`).
:func:`~hybrid_impedance.experiment.build.build_case` is the one builder, and
:meth:`ExperimentRun.save` writes the run folder from the
:class:`~hybrid_impedance.schema.Experiment` it ran, dumped as YAML.
"""

from __future__ import annotations

import io
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..control.compensators import (
    Compensator,
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
    RehearsalOutcome,
)
from ..control.estimators import AccelerationEstimator
from ..errors import (
    ConfigError,
    HybridImpedanceError,
    ParameterError,
    PluginError,
    SimulationFault,
)
from ..plants.base import Plant
from ..registry import COMPENSATORS, CompensatorContext
from ..schema import Case, Experiment, NeuralNetwork, NoCompensation
from ..schema.base import Spec
from ..simulation.loop import Event, SimulationResult
from .build import BuiltCase, build_case
from .rehearsal import rehearsal_case, rehearsal_data

__all__ = ["BASELINE_LOOP_S", "build_compensator", "CaseRun", "CompensatorChoice", "ExperimentRun",
           "make_compensator", "output_writers", "prepare_experiment", "run_case",
           "run_experiment", "run_built_case", "write_run_folder"]


#: A case's compensator: a registered section (``NoCompensation()``, ``NeuralNetwork()``,
#: a plug-in's) or a live :class:`Compensator`.
CompensatorChoice = Spec | Compensator
#: ``cache[(BASELINE_LOOP_S, key)]``: s the shared uncompensated run of ``key`` took.
BASELINE_LOOP_S = "loop_s"


@dataclass
class CaseRun:
    """One case's outcome: logs, metrics and what its compensator saved.

    Attributes:
        name: case name.
        built: what was run.
        result: the logs.
        metrics: scalar figures of merit (``metrics.json``).
        artifacts: the compensator's files for the run folder, suffix → contents
            (:meth:`~hybrid_impedance.control.compensators.Compensator.artifacts`;
            written as ``<case>_<suffix>``).
        training_losses: the off-line stage's loss per epoch (its rehearsal).
        config: the case, when it has a YAML form.
        seed: the seed of the case's random numbers (None when none were drawn).
        plant_record: a real-time plant's per-cycle record of this case's run
            (``<case>_plant.npz`` in the run folder), or None.
        loop_s: s of wall time of this case's closed-loop simulation (the
            compensated run only: a rehearsal and an off-line stage are not in
            it; for the uncompensated case the shared baseline's own run, timed
            once), or None when nothing was simulated for it. Never part of
            ``metrics`` (which stay deterministic).
    """

    name: str
    built: BuiltCase
    result: SimulationResult
    metrics: dict
    artifacts: dict[str, bytes] = field(default_factory=dict)
    training_losses: list[float] = field(default_factory=list)
    config: Case | None = None
    seed: int | None = None
    plant_record: dict | None = None
    loop_s: float | None = None

    def _weights(self, suffix: str) -> NetworkWeights | None:
        data = self.artifacts.get(suffix)
        if data is None:
            return None
        with np.load(io.BytesIO(data)) as f:
            return NetworkWeights(*(np.array(f[k]) for k in ("W1", "B1", "W2", "B2")))

    @property
    def weights_initial(self) -> NetworkWeights | None:
        """The network's initial weights (from ``artifacts["weights_initial.npz"]``), or None."""
        return self._weights("weights_initial.npz")

    @property
    def weights_final(self) -> NetworkWeights | None:
        """The network's final weights (from ``artifacts["weights_final.npz"]``), or None."""
        return self._weights("weights_final.npz")


@dataclass
class ExperimentRun:
    """The cases of one experiment, run: what ``hic-run`` prints and writes.

    Attributes:
        name: experiment (run-folder) name.
        cases: case name → :class:`CaseRun`.
        spec: the experiment that ran, when it has a YAML form.
        compare: reference numbers per case, printed beside the results.
    """

    name: str
    cases: dict[str, CaseRun]
    spec: Experiment | None = None
    compare: dict = field(default_factory=dict)

    @property
    def config(self) -> dict | None:
        """The resolved config mapping (``config.resolved.yaml``), or None."""
        return None if self.spec is None else self.spec.raw

    @property
    def metrics(self) -> dict[str, dict]:
        """Case name → metrics."""
        return {name: r.metrics for name, r in self.cases.items()}

    def table(self) -> str:
        """The SSE table ``hic-run`` prints."""
        from .run_folder import sse_table

        return sse_table(self.metrics, self.compare)

    def save(self, out: str | os.PathLike, *, figures: bool = True, force: bool = False,
             html: bool = False):
        """Write the run folder ``hic-run`` writes; returns its path.

        CSV logs, metrics.json, weights, events, figures and, when the
        experiment has a YAML form, ``config.resolved.yaml`` that ``hic-run``
        repeats exactly.
        """
        return write_run_folder(out, self.cases, name=self.name, spec=self.spec,
                                compare=self.compare, figures=figures, force=force, html=html)


def output_writers(runs: Mapping, *, compare: Mapping | None = None, figures: bool = True,
                   html: bool = False) -> list[Callable[[Path], object]]:
    """What a run folder holds beside the logs: figures, HTML replays (opt-in), plant records.

    A real-time plant's per-cycle record goes to ``<case>_plant.npz``.

    Each is a callable ``writer(folder)`` for
    :meth:`~hybrid_impedance.experiment.run_folder.RunFolder.write`; matplotlib and meshcat
    are imported only when one runs.
    """
    writers: list[Callable[[Path], object]] = []
    if html:
        def replays(folder: Path) -> None:
            from ..viz import write_case_html

            write_case_html(runs.values(), folder)
        writers.append(replays)
    if any(getattr(r, "plant_record", None) is not None for r in runs.values()):
        def plant_records(folder: Path) -> None:
            from ..files import atomic_write

            for case, r in runs.items():
                if r.plant_record is not None:
                    buf = io.BytesIO()
                    np.savez(buf, **r.plant_record)
                    atomic_write(folder / f"{case}_plant.npz", buf.getvalue())
        writers.append(plant_records)
    if figures:
        def pictures(folder: Path) -> None:
            from ..viz.figures import write_figures

            write_figures({c: r.result for c, r in runs.items()},
                          {c: r.metrics for c, r in runs.items()}, folder / "figures", compare)
        writers.append(pictures)
    return writers


def write_run_folder(out: str | os.PathLike, runs: Mapping, *, name: str, spec=None,
                     compare: Mapping | None = None, figures: bool = True, html: bool = False,
                     force: bool = False) -> Path:
    """Write a run folder exactly as ``hic-run`` does (see :meth:`RunFolder.write`).

    Args:
        figures: write the PNG figures (``figures/``).
        html: write ``<case>.html``, a standalone replay per case (meshcat).

    Raises:
        RunFolderExistsError: ``out`` exists and ``force`` is False.
    """
    from .run_folder import RunFolder

    folder = RunFolder(out, force=force)
    if folder.restored:
        print(f"restored {folder.out} from {folder.out.name}.old (a replacement was "
              "interrupted)", file=sys.stderr)
    return folder.write(runs, name=name, spec=spec, compare=compare,
                        extras=output_writers(runs, compare=compare, figures=figures, html=html))


# --------------------------------------------------------------------------- running


class _Deferred(Exception):
    """A factory asked for its rehearsal while the case was only being checked."""


def build_compensator(spec: CompensatorChoice, m: int, seed: int,
                      rehearsal: Callable[[], SimulationResult],
                      acceleration: Callable[[], AccelerationEstimator] | None = None
                      ) -> Compensator:
    """The compensator of a choice and task dimension m (not yet rehearsed).

    A section is built by its registered factory
    (:data:`~hybrid_impedance.registry.COMPENSATORS`); a :class:`Compensator`
    instance is used as it is. ``seed`` is the case's, used when the section
    names none; ``rehearsal`` returns the rehearsal run (``ctx.baseline`` of a
    factory that fits in itself rather than in
    :meth:`~hybrid_impedance.control.compensators.Compensator.rehearse`).
    ``acceleration`` makes the case's acceleration estimator (for a compensator
    that needs one: :attr:`~hybrid_impedance.registry.CompensatorContext.acceleration`).

    Raises:
        ConfigError: on ``compensator``: the instance's outputs do not match m, or
            the factory refused a value (a ``ParameterError``, named at its key).
    """
    if isinstance(spec, Compensator):
        comp = spec
    else:
        try:
            comp = COMPENSATORS.build(spec, CompensatorContext(m, seed, rehearsal,
                                                               acceleration=acceleration))
        except ParameterError as exc:  # a factory's domain error, at its key
            raise ConfigError(f"compensator.{exc.key}" if exc.key else "compensator",
                              exc.message) from None
    if comp.m is not None and comp.m != m:
        raise ConfigError("compensator", f"compensator has {comp.m} outputs, the task "
                          f"has {m} axes")
    return comp


def make_compensator(spec: CompensatorChoice, m: int, baseline: Callable[[], SimulationResult],
                     seed: int = 0,
                     acceleration: Callable[[], AccelerationEstimator] | None = None, *,
                     built: BuiltCase | None = None):
    """(compensator, the network's initial weights or None, off-line losses), rehearsed.

    The scripts' form of :func:`build_compensator` followed by the rehearsal on
    ``baseline()``'s run (the paper's procedure): the compensator is returned
    after :meth:`~hybrid_impedance.control.compensators.Compensator.rehearse`.
    ``acceleration`` is as in :func:`build_compensator`.
    ``built`` gives the rehearsal record the controller's model (needed by
    ``identified``); without it the record's ``estimate`` is None. A failed
    off-line stage is not raised here (the network's non-finite weights are
    returned as before; ``identified`` then outputs zero): :func:`run_built_case`
    turns it into the case's ``training_diverged`` fault.
    """
    comp = build_compensator(spec, m, seed, baseline, acceleration)
    losses: list[float] = []
    if comp.rehearses():
        base = baseline()
        dt = built.dt if built is not None else float(base.t[1] - base.t[0])
        outcome = comp.rehearse(rehearsal_data(
            base, dt, built.estimate if built is not None else None, "paper"))
        losses = list(outcome.losses)
    w0 = comp.initial_weights.copy() if isinstance(comp, NeuralCompensator) else None
    return comp, w0, losses


def _diverged(baseline: SimulationResult, outcome: RehearsalOutcome) -> SimulationResult:
    """The off-line stage failed: a fault of this case, with no samples."""
    losses = list(outcome.losses)
    fault = SimulationFault("training_diverged", 0.0, str(outcome.failure), {"losses": losses})
    return replace(baseline.truncated(0), completed=False, fault=fault,
                   events=[Event(0.0, fault.kind, fault.values)])


def run_built_case(sc: BuiltCase, spec: CompensatorChoice, name: str,
                 baseline: Callable[[], SimulationResult], seed: int = 0, *,
                 rehearsal: Callable[[], SimulationResult] | None = None,
                 mode: str = "paper") -> CaseRun:
    """Run one case of a :class:`BuiltCase`.

    Args:
        baseline: returns its uncompensated run (the result of ``none``).
        rehearsal: returns the rehearsal run a compensator that
            :meth:`~hybrid_impedance.control.compensators.Compensator.rehearses`
            is given (default ``baseline``: the paper's procedure); ``mode`` names it.
    """
    rehearse_on = baseline if rehearsal is None else rehearsal
    comp = build_compensator(spec, sc.task.m, seed, rehearse_on,
                             sc.compensator_acceleration())
    outcome = RehearsalOutcome()
    if comp.rehearses():
        outcome = comp.rehearse(rehearsal_data(rehearse_on(), sc.dt, sc.estimate, mode))
    loop_s = None
    if isinstance(spec, NoCompensation):
        result = baseline()
    elif outcome.failure is not None:
        result = _diverged(baseline(), outcome)
    else:
        t0 = time.perf_counter()
        result = sc.run(comp)
        loop_s = time.perf_counter() - t0
    drawn_seed = getattr(spec, "drawn_seed", None)  # a section that draws names its seed
    drawn = drawn_seed(seed) if callable(drawn_seed) else None
    metrics = sc.metrics(result)
    record = _plant_record(sc.plant)
    if record is not None:  # a real-time plant's own per-cycle figures (this case's run)
        metrics["plant_timing"] = {k: (None if not np.isfinite(v) else v)
                                   for k, v in sc.plant.timing().items()}  # type: ignore[attr-defined]
    return CaseRun(name, sc, result, metrics, _artifacts(comp), list(outcome.losses),
                   seed=drawn, plant_record=record, loop_s=loop_s)


def _artifacts(comp: Compensator) -> dict[str, bytes]:
    """The compensator's files, their suffixes checked to be plain file names.

    Raises:
        PluginError: a suffix with a folder in it (it would be written outside the run folder).
    """
    files = comp.artifacts()
    for suffix in files:
        if not suffix or Path(suffix).name != suffix or suffix in (".", ".."):
            raise PluginError(f"{type(comp).__name__}.artifacts() names {suffix!r}: a file "
                              "suffix must be a plain file name (no folder)")
    return dict(files)


def _plant_record(plant: Plant) -> dict | None:
    """A plant's own per-cycle record of the run it just made, if it keeps one.

    A real robot's plant (:class:`~hybrid_impedance.plants.franka.FrankaPlant`) keeps
    one (``record()``, ``timing()``: compute time, loop period, deadline misses,
    success rate); None for a plant without, or one that did not run this case.
    """
    record, timing = getattr(plant, "record", None), getattr(plant, "timing", None)
    if not (callable(record) and callable(timing)):
        return None
    rec = record()
    return rec if len(rec.get("t", ())) else None


def _shared_run(cache: dict, key: str, sc: BuiltCase) -> SimulationResult:
    """The uncompensated run of ``sc`` under ``key``: simulated once, timed once, shared."""
    if key not in cache:
        t0 = time.perf_counter()
        cache[key] = sc.run(NoCompensator(sc.task.m))
        cache[(BASELINE_LOOP_S, key)] = time.perf_counter() - t0
    return cache[key]


def _rehearsal_built(case: Case) -> tuple[Case, BuiltCase]:
    """The rehearsal's case and its built case (errors prefixed ``rehearsal:``)."""
    reh = rehearsal_case(case)
    try:
        return reh, build_case(reh)
    except HybridImpedanceError as exc:
        exc.args = (f"rehearsal ({case.rehearsal.mode}): {exc}",)
        raise


def run_case(case: Case, *, cache: dict | None = None,
             built: BuiltCase | None = None) -> CaseRun:
    """Build (unless given) and run one case.

    ``cache`` shares uncompensated runs between cases: the without-NN case
    doubles as the with-NN case's rehearsal in the paper's procedure, and one
    fair rehearsal serves every case whose rehearsal is the same.
    """
    cache = {} if cache is None else cache
    sc = build_case(case) if built is None else built
    key = case.uncompensated_key()
    robot = _on_robot(case, sc)

    def baseline() -> SimulationResult:
        return _shared_run(cache, key, sc)

    rehearsal = None
    if robot and not isinstance(case.compensator, NoCompensation):
        def rehearsal() -> SimulationResult:  # a compensator never rehearses on a real arm
            return _own_plant_baseline(case, cache)
    elif case.rehearsal.fair:
        def rehearsal() -> SimulationResult:
            reh = rehearsal_case(case)
            rkey = reh.uncompensated_key()
            if rkey not in cache:
                cache[rkey] = _rehearsal_built(case)[1].run(NoCompensator(sc.task.m))
            return cache[rkey]

    run = run_built_case(sc, case.compensator, case.name, baseline, case.seed,
                       rehearsal=rehearsal, mode=case.rehearsal.mode)
    run.config = case
    if isinstance(case.compensator, NoCompensation):
        run.loop_s = cache.get((BASELINE_LOOP_S, key))
    return run


def _on_robot(case: Case, sc: BuiltCase) -> bool:
    """A real arm's checks before it moves; True when the plant is one (``real_robot``).

    Its plant derives its safety envelope from the task (``bind_task``), and the
    network's unbounded on-line rule (the paper's ``backprop``) is refused
    unless the plant's options allow it (``plant.franka.allow_unbounded_learning``).

    Raises:
        ConfigError: on ``compensator.learning.rule``, or on the plant key the
            envelope names.
    """
    if not getattr(sc.plant, "real_robot", False):
        return False
    try:
        sc.plant.bind_task(sc)  # type: ignore[attr-defined]
    except ParameterError as exc:
        raise ConfigError(f"plant.franka.{exc.key}", exc.message) from None
    comp = case.compensator
    if isinstance(comp, NeuralNetwork) and comp.learning.rule == "backprop" \
            and not getattr(sc.plant, "unbounded_learning_allowed", False):
        raise ConfigError("compensator.learning.rule", "the paper's unbounded rule "
                          "(backprop) is refused on a real robot: choose a bounded one "
                          "(projection, sigma_modification, e_modification; docs/robots.md) "
                          "or set plant.franka.allow_unbounded_learning: true")
    return True


def _own_plant_baseline(case: Case, cache: dict) -> SimulationResult:
    """The uncompensated run of ``case`` on our own plant with the nominal model (a robot's fit).

    The case's robot section is the nominal arm, its estimate the controller's,
    its wall and friction the simulated surface and joints; cached like a baseline.
    """
    from ..schema import PlantChoice

    own = case.model_copy(update={"plant": PlantChoice(engine="pinocchio"),
                                  "compensator": NoCompensation()})
    key = ("own_plant", own.uncompensated_key())
    if key not in cache:
        sc = build_case(own)
        cache[key] = sc.run(NoCompensator(sc.task.m))
    return cache[key]


def _case_names(cfg: Experiment, cases: list[str] | None) -> list[str]:
    names = list(cfg.cases) if cases is None else cases
    for c in names:
        if c not in cfg.cases:
            raise ConfigError("cases", f"no case '{c}'; cases: {', '.join(cfg.cases)}")
    return names


def _deferred() -> SimulationResult:
    raise _Deferred


def _prepare(case: Case) -> BuiltCase:
    """Build the case, its rehearsal's (fair mode) and its compensator, to check them.

    The compensator is built once here and dropped, so that a section its
    factory refuses (a missing weights file, a plug-in's bad value) is reported
    before the first case runs; a factory that asks for its rehearsal run in
    itself is checked when the case runs.
    """
    built = build_case(case)
    _on_robot(case, built)
    if case.rehearsal.fair:
        _rehearsal_built(case)
    try:
        build_compensator(case.compensator, built.task.m, case.seed, _deferred)
    except _Deferred:
        pass
    return built


def prepare_experiment(cfg: Experiment, cases: list[str] | None = None) -> dict[str, BuiltCase]:
    """Build every named case (once) without running it.

    All bad input (URDF, names, reachability, limits, weights files) is
    reported before the first case runs, not hours into a sweep.

    Raises:
        ConfigError, URDFError, TaskError: the first problem found; prefixed
            with ``case <name>:`` when only that case (not the base) has it.
    """
    out = {}
    for name in _case_names(cfg, cases):
        try:
            out[name] = _prepare(cfg.cases[name])
        except HybridImpedanceError as exc:
            if len(cfg.cases) > 1 and _error_of(cfg.base) != str(exc):
                exc.args = (f"case {name}: {exc}",)  # the message stays one line
            raise
    return out


def _error_of(case: Case) -> str | None:
    try:
        _prepare(case)
    except HybridImpedanceError as exc:
        return str(exc)
    return None


def run_experiment(cfg: Experiment, cases: list[str] | None = None,
                   progress: Callable[[str], None] | None = None,
                   built: dict[str, BuiltCase] | None = None,
                   done: Callable[[str, CaseRun], None] | None = None) -> dict[str, CaseRun]:
    """Run the named cases (default: all) of an experiment, in order.

    ``built`` are the cases :func:`prepare_experiment` built (built here otherwise).
    ``done(name, run)`` is called after each case (``hic-run`` writes it to disk
    there). A plant with a ``close()`` (a robot's: it serves one client) is
    closed after its case, whatever happens; a case interrupted by a signal
    (fault ``interrupted``) ends the experiment.
    """
    names = _case_names(cfg, cases)
    built = prepare_experiment(cfg, names) if built is None else built
    cache: dict = {}
    out = {}
    for name in names:
        if progress:
            progress(name)
        try:
            out[name] = run_case(cfg.cases[name], cache=cache, built=built[name])
        finally:
            close = getattr(built[name].plant, "close", None)
            if callable(close):
                close()
        if done:
            done(name, out[name])
        fault = out[name].result.fault
        if fault is not None and fault.kind == "interrupted":
            break
    return out
