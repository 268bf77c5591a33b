"""Plug-ins by name: one registry at each choice point of a config.

A choice point is a config section that names what to build by a tag key; each
registry's factory is ``factory(spec, ctx)`` with the context record of its row:

===================  =================  =============  =========================  ==================
registry             group              tag key        YAML section               ``ctx``
===================  =================  =============  =========================  ==================
``COMPENSATORS``     ``.compensators``  ``type``       ``compensator``            CompensatorContext
``ENVIRONMENTS``     ``.environments``  ``model``      ``wall``                   EnvironmentContext
``PLANTS``           ``.plants``        ``engine``     ``plant``                  PlantContext
``ESTIMATORS``       ``.estimators``    ``estimator``  ``sensors.acceleration``   EstimatorContext
``SENSORS``          ``.sensors``       ``type``       ``sensors``                SensorContext
``SCENARIOS``        ``.scenarios``     ``name``       ``hic-bench --scenarios``  ScenarioContext
``CONTACT_LAWS``     ``.contact_laws``  ``law``        ``wall.law``               ContactLawContext
===================  =================  =============  =========================  ==================

(an entry-point group is ``hybrid_impedance`` followed by its column's suffix).

Each :class:`Entry` is a name, its spec type (a
:class:`~hybrid_impedance.schema.base.Spec` subclass, or a frozen dataclass,
whose tag field is ``Literal["<name>"]``, with its own validated options) and
its factory, which turns a spec and the registry's context into the runtime
object. This module imports nothing of the package but
:mod:`hybrid_impedance.errors`, for typing neither (docs/design.md's layer
table puts it at the bottom), and names no module. The built-ins are the
package's own entry points: each an ``*ENTRY`` beside its section type, listed in
``pyproject.toml`` under the groups below and registered, in that order, by
``hybrid_impedance.entry_points`` (which importing the package imports, so any
import of this module finds them registered; the install's metadata is not read
for them, since it may be stale). A third-party package registers through its
entry-point group, named after the entry, whose object is the :class:`Entry`::

    [project.entry-points."hybrid_impedance.compensators"]
    deadband = "my_package.deadband:ENTRY"

Entry points are loaded once, lazily, on the registry's first use: before the
first config is validated, after the built-ins; a plug-in may not take a
built-in's name. The schema's sections that are choices validate through the
registry (``Annotated[..., COMPENSATORS.choice()]``), so a plug-in's name is
valid in YAML with its own options, checked at their key; an unknown name is one
line that lists the registered ones. A factory of an earlier release's signature
(``factory(spec)``, ``factory(spec, dt)``, ``factory(spec, n, dt)``,
``factory(spec, arm)``) is still called so, with one ``FutureWarning`` when it
registers.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from .errors import PluginError, UnknownNameError

__all__ = ["COMPENSATORS", "CONTACT_LAWS", "ENVIRONMENTS", "ESTIMATORS", "PLANTS", "SCENARIOS",
           "SENSORS", "CompensatorContext", "ContactLawContext", "Entry", "EnvironmentContext",
           "EstimatorContext", "PlantContext", "Registry", "ScenarioContext", "SectionError",
           "SensorContext", "UnknownChoiceError"]


class UnknownChoiceError(UnknownNameError, ValueError):
    """A name that no entry of a registry has; lists the registered names.

    A :class:`ValueError` too, so a schema validator reports it at the tag's key.

    Attributes:
        key: the tag key (``type``, ``model``, ...), for the config layer.
    """

    def __init__(self, kind: str, key: str, name: str, valid: list[str]):
        self.kind = kind
        self.key = key
        super().__init__(name, valid)


@dataclass(frozen=True)
class Entry:
    """One choice: its name, the type of its config section and what builds it.

    Attributes:
        name: the tag's value that selects it (``wall.model: <name>``).
        spec: the section's type; its tag field admits ``name``.
        factory: builds the runtime object from a validated ``spec``; its
            arguments are the registry's ``signature``.
    """

    name: str
    spec: type
    factory: Callable[..., Any]


@dataclass(frozen=True)
class CompensatorContext:
    """What a compensator factory may need beyond its section.

    Attributes:
        m: task dimension (the compensator has m outputs).
        seed: the case's seed (for the factory's random numbers).
        baseline: returns the case's rehearsal run, a
            :class:`~hybrid_impedance.simulation.loop.SimulationResult` (uncompensated; the same
            point's own in ``rehearsal.mode: paper``, another reference and seed
            in ``fair``), simulated on first call, then shared. An off-line fit
            belongs in the compensator's ``rehearses()``/``rehearse(data)`` hooks;
            this stays for factories that fit in themselves.
        training_losses: off-line fit losses per epoch; a factory that fits
            appends them here for the run record.
        acceleration: makes a fresh acceleration estimator of the case's choice
            (``sensors.acceleration``, or its default: never the oracle with
            non-ideal sensors), for a compensator that needs an acceleration, so
            that it estimates as ε does; None (ideal sensors and the oracle, or
            no case): the compensator's own difference of the measured velocity.
    """

    m: int
    seed: int
    baseline: Callable[[], Any]
    training_losses: list[float] = dataclasses.field(default_factory=list)
    acceleration: Callable[[], Any] | None = None


@dataclass(frozen=True)
class PlantContext:
    """What a plant factory is given beside its section.

    Attributes:
        robot: the true arm, a :class:`~hybrid_impedance.robot.model.RobotModel`.
        friction: its joint friction (per joint, already broadcast), a
            :class:`~hybrid_impedance.robot.model.Friction`.
        environment: what the tool touches (built from the ``wall`` section).
        control_period: s.
        substeps: integration steps per control period (``simulation.integration_step``).
        integrator: ``simulation.integrator``.
    """

    robot: Any  # RobotModel: the registry imports nothing above it, for typing neither
    friction: Any  # Friction
    environment: Any
    control_period: float
    substeps: int
    integrator: str


@dataclass(frozen=True)
class EnvironmentContext:
    """What an environment factory is given beside its section: nothing yet.

    A record all the same, so that every registry's factory is ``factory(spec,
    ctx)`` and a field added later (what a wall may need of the case) breaks no
    plug-in.
    """


@dataclass(frozen=True)
class ContactLawContext:
    """What a contact law's factory is given beside its section: nothing yet (as above)."""


@dataclass(frozen=True)
class EstimatorContext:
    """What an acceleration estimator's factory is given beside its section.

    Attributes:
        dt: the control period, s (the estimator runs once per period).
    """

    dt: float


@dataclass(frozen=True)
class SensorContext:
    """What a sensor factory is given beside its section.

    Attributes:
        n: joints of the arm (the encoders' size).
        dt: the control period, s.
    """

    n: int
    dt: float


@dataclass(frozen=True)
class ScenarioContext:
    """What a benchmark scenario's factory is given beside its section.

    Attributes:
        arm: the arm the scenario transforms, a
            :class:`~hybrid_impedance.studies.bench.scenarios.base.ArmFacts` (typed ``Any``:
            the registry imports nothing above it).
    """

    arm: Any  # ArmFacts


def _tag_values(spec: type, tag: str) -> tuple[Any, ...]:
    """The values a spec type's tag field admits (its ``Literal``'s arguments)."""
    fields = getattr(spec, "model_fields", None)
    if fields is not None:
        annotation = fields[tag].annotation if tag in fields else None
    else:
        try:
            annotation = typing.get_type_hints(spec).get(tag)
        except (NameError, TypeError):
            annotation = None
    return _literal_values(annotation)


def _literal_values(annotation: Any) -> tuple[Any, ...]:
    if typing.get_origin(annotation) is typing.Literal:
        return typing.get_args(annotation)
    return tuple(v for arg in typing.get_args(annotation) for v in _literal_values(arg))


class Registry:
    """The entries of one choice point, by name (see the module's table).

    Args:
        kind: what an entry is (``compensator``), for messages.
        group: the entry-point group third parties register in.
        tag: the key of the section that names the entry.
        default: the entry of a section that gives no tag.
        context: the type of the factory's second argument (a frozen dataclass).
        returns: what a factory returns, for documentation and messages.
        legacy: the context's fields the factories of an earlier release took
            as positional arguments (``("n", "dt")``: ``factory(spec, n, dt)``),
            or None. Such a factory is still called so, with one
            ``FutureWarning`` when it registers (see :meth:`register`).

    The built-ins register from the package's own list (``hybrid_impedance.entry_points``,
    its entry points); the registry names no module.
    """

    def __init__(self, kind: str, group: str, tag: str, default: str, context: type,
                 returns: str = "Any", legacy: tuple[str, ...] | None = None):
        self.kind, self.group, self.tag, self.default = kind, group, tag, default
        self.context, self.legacy = context, legacy
        self.signature = f"factory(spec, ctx: {context.__name__}) -> {returns}"
        self._entries: dict[str, Entry] = {}
        self._calls: dict[str, Callable[[Any, Any], Any]] = {}
        self._ready = False

    # ---- registering

    def register(self, entry: Entry) -> Entry:
        """Add ``entry``; returns it.

        A factory of the earlier signature of this registry (``factory(spec)``
        for an environment, ``factory(spec, dt)`` for an estimator whose second
        parameter is named ``dt``, ``factory(spec, n, dt)`` for sensors,
        ``factory(spec, arm)`` for a scenario whose second parameter is named
        ``arm``) is called with the context's fields, and warned about once, here.

        Raises:
            PluginError: the name is taken by another entry, or the spec's tag
                field does not admit it.
        """
        if not isinstance(entry, Entry):
            raise PluginError(f"a {self.kind} plug-in must be a hybrid_impedance.registry."
                              f"Entry, got {type(entry).__name__}")
        old = self._entries.get(entry.name)
        if old is not None and old != entry:
            raise PluginError(f"{self.kind} '{entry.name}' is registered twice "
                              f"({_where(old.spec)} and {_where(entry.spec)})")
        if entry.name not in _tag_values(entry.spec, self.tag):
            raise PluginError(f"{self.kind} '{entry.name}': {_where(entry.spec)} needs a "
                              f"field {self.tag}: Literal[\"{entry.name}\"]")
        self._calls[entry.name] = self._caller(entry)
        self._entries[entry.name] = entry
        return entry

    def _caller(self, entry: Entry) -> Callable[[Any, Any], Any]:
        """``factory(spec, ctx)``, or the earlier signature's adapter (one warning)."""
        factory, legacy = entry.factory, self.legacy
        if legacy is None or not _takes_old_arguments(factory, legacy):
            return factory
        old = ", ".join(("spec", *legacy))
        warnings.warn(f"{self.kind} '{entry.name}' ({_where(entry.spec)}): factory({old}) is "
                      f"the signature of hybrid-impedance 0.x; write factory(spec, ctx: "
                      f"{self.context.__name__}) and read "
                      f"{', '.join('ctx.' + k for k in legacy) or 'nothing from ctx'} "
                      "(the old one will be refused in a later release)",
                      FutureWarning, stacklevel=3)
        return lambda spec, ctx: factory(spec, *(getattr(ctx, k) for k in legacy))

    def unregister(self, name: str) -> None:
        """Remove an entry (tests, interactive sessions); unknown names are ignored."""
        self._entries.pop(name, None)
        self._calls.pop(name, None)

    def _ensure(self) -> None:
        """Load the plug-ins' entry points, once (the built-ins are registered by then).

        The package's own entry points (``hybrid_impedance.*`` objects) are
        skipped: they are the built-ins, registered from the package's list
        (``hybrid_impedance.entry_points``, checked against ``pyproject.toml`` by a
        test), so a stale or missing install's metadata changes nothing.

        Raises:
            PluginError: a plug-in fails to load, is not named after its entry,
                or takes a name already registered (a built-in's: it would replace it).
        """
        if self._ready:
            return
        self._ready = True
        for ep in metadata.entry_points(group=self.group):
            if ep.value.split(":")[0].split(".")[0] == "hybrid_impedance":
                continue
            try:
                obj = ep.load()
            except Exception as exc:  # a plug-in's import error is the user's to fix
                raise PluginError(f"{self.group} plug-in '{ep.name}' ({ep.value}) failed to "
                                  f"load: {type(exc).__name__}: {exc}") from exc
            if isinstance(obj, Entry) and obj.name != ep.name:
                raise PluginError(f"{self.group} plug-in '{ep.name}' ({ep.value}) is an "
                                  f"entry named '{obj.name}'; name the entry point after it")
            old = self._entries.get(ep.name)
            if old is not None and old != obj:
                raise PluginError(f"{self.group} plug-in '{ep.name}' ({ep.value}) takes the "
                                  f"name of the {self.kind} '{ep.name}' already registered "
                                  f"({_where(old.spec)}), which it may not replace; "
                                  "rename it")
            self.register(obj)

    # ---- looking up

    def names(self) -> tuple[str, ...]:
        """The registered names, built-ins first."""
        self._ensure()
        return tuple(self._entries)

    def entry(self, name: str) -> Entry:
        """The entry named ``name``.

        Raises:
            UnknownChoiceError: listing the registered names.
        """
        self._ensure()
        if name not in self._entries:
            raise UnknownChoiceError(self.kind, self.tag, str(name), list(self._entries))
        return self._entries[name]

    def entry_of(self, spec: Any) -> Entry:
        """The entry that ``spec`` (a validated section) selects.

        A tag that is not a name (a plant factory given as ``engine`` from
        Python) selects the default entry.
        """
        name = getattr(spec, self.tag, self.default)
        return self.entry(name if isinstance(name, str) else self.default)

    def build(self, spec: Any, *args: Any) -> Any:
        """The runtime object of a validated section: its entry's ``factory(spec, ctx)``.

        ``build(spec, ctx)``; the earlier calls ``build(spec, *legacy)`` (``ENVIRONMENTS.
        build(spec)``, ``SENSORS.build(spec, n, dt)``, ...) make the context from their
        arguments, with a ``FutureWarning``.

        Raises:
            TypeError: neither a context record of this registry nor its earlier arguments.
        """
        if len(args) == 1 and isinstance(args[0], self.context):
            ctx = args[0]
        elif self.legacy is not None and len(args) == len(self.legacy):
            warnings.warn(f"{self.kind}s: build(spec, {', '.join(self.legacy)}) is the call of "
                          f"hybrid-impedance 0.x; pass a {self.context.__name__}",
                          FutureWarning, stacklevel=2)
            ctx = self.context(*args)
        else:
            raise TypeError(f"{self.kind} factories take a {self.context.__name__}, got "
                            f"{', '.join(type(a).__name__ for a in args) or 'nothing'}")
        entry = self.entry_of(spec)
        return self._calls[entry.name](spec, ctx)

    def spec_types(self) -> tuple[type, ...]:
        """The spec types of every entry (one each, in order)."""
        self._ensure()
        return tuple(dict.fromkeys(e.spec for e in self._entries.values()))

    # ---- the schema's view

    def choice(self, *live: type) -> _Choice:
        """The annotation marker of a section that is this choice.

        ``Annotated[Spec, COMPENSATORS.choice()]``; ``live`` types are accepted
        as they are (a section may hold a live object, with no YAML form).
        """
        return _Choice(self, live)

    def validate(self, value: Any, live: tuple[type, ...] = ()) -> Any:
        """A section: a live object or spec as it is, a mapping by its tag's entry.

        Raises:
            ValueError: a :class:`SectionError` carrying the section's own validation
                error (the schema's error formatting names its sub-key), or
                :class:`UnknownChoiceError` on the tag.
        """
        from pydantic import ValidationError

        if live and isinstance(value, live):
            return value
        if isinstance(value, self.spec_types()):
            self.entry_of(value)
            return value
        if not isinstance(value, Mapping):
            raise ValueError(f"needs a mapping with '{self.tag}: <{self.kind}>' (one of "
                             f"{', '.join(self.names())}), got {type(value).__name__}")
        name = value.get(self.tag, self.default)
        entry = self.entry(name if isinstance(name, str) else self.default)
        try:
            return _adapter(entry.spec).validate_python(dict(value))
        except ValidationError as exc:
            raise SectionError(exc, entry.spec) from None


class SectionError(ValueError):
    """A chosen section failed its own spec's validation.

    A :class:`ValueError`, so pydantic reports it at the section's key; the
    schema's error formatting (:func:`hybrid_impedance.schema.base.error_parts`)
    reads ``error`` against ``spec`` to name the sub-key.

    Attributes:
        error: the section's ``pydantic.ValidationError``.
        spec: the entry's spec type the section was validated as.
    """

    def __init__(self, error: Any, spec: type):
        self.error, self.spec = error, spec
        super().__init__(str(error).splitlines()[0] if str(error) else type(error).__name__)


@dataclass(frozen=True)
class _Choice:
    """``Annotated`` metadata: validate and save a section through a registry."""

    registry: Registry
    live: tuple[type, ...]

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> Any:
        from pydantic_core import core_schema

        # saved by the value's own type (inferred, without a Python call per section)
        return core_schema.no_info_plain_validator_function(
            lambda v: self.registry.validate(v, self.live),
            serialization=core_schema.simple_ser_schema("any"))

    def spec_types(self) -> tuple[type, ...]:
        """The section's possible types (for the sweep's dotted keys)."""
        return self.registry.spec_types()


_ADAPTERS: dict[type, Any] = {}


def _adapter(spec: type) -> Any:
    from pydantic import TypeAdapter

    if spec not in _ADAPTERS:
        _ADAPTERS[spec] = TypeAdapter(spec)
    return _ADAPTERS[spec]


def _where(spec: type) -> str:
    return f"{spec.__module__}.{spec.__qualname__}"


def _takes_old_arguments(factory: Callable[..., Any], legacy: tuple[str, ...]) -> bool:
    """Whether ``factory`` has the earlier positional signature ``(spec, *legacy)``.

    By count; where the count is the new one's (two), by the second parameter's
    name (``dt``, ``arm``: the earlier documented ones), since ``ctx`` and ``dt``
    cannot be told apart otherwise.
    """
    try:
        params = list(inspect.signature(factory).parameters.values())
    except (TypeError, ValueError):  # a builtin without a signature: the new one
        return False
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return False
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if len(positional) != 1 + len(legacy):
        return False
    return len(legacy) != 1 or positional[1].name == legacy[0]


COMPENSATORS = Registry(
    "compensator", "hybrid_impedance.compensators", "type", "none", CompensatorContext,
    "Compensator")
ENVIRONMENTS = Registry(
    "environment", "hybrid_impedance.environments", "model", "mills_lockhorst",
    EnvironmentContext, "Environment", legacy=())
PLANTS = Registry(
    "plant", "hybrid_impedance.plants", "engine", "pinocchio", PlantContext, "Plant")
ESTIMATORS = Registry(
    "estimator", "hybrid_impedance.estimators", "estimator", "ideal", EstimatorContext,
    "AccelerationEstimator", legacy=("dt",))
SENSORS = Registry(
    "sensor", "hybrid_impedance.sensors", "type", "standard", SensorContext, "Sensor",
    legacy=("n", "dt"))
SCENARIOS = Registry(
    "scenario", "hybrid_impedance.scenarios", "name", "paper", ScenarioContext,
    "list[Variant]", legacy=("arm",))
CONTACT_LAWS = Registry(
    "contact law", "hybrid_impedance.contact_laws", "law", "mills_lockhorst",
    ContactLawContext, "ContactLaw")
