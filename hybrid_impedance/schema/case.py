"""A case (one simulation: every section) and an experiment (a config file)."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, ClassVar

from pydantic import Field, field_validator, model_serializer, model_validator

from ..errors import ParameterError
from ..plants.actuation import ActuationSpec
from ..plants.environments import Environment
from ..plants.integrators import Integrator
from ..registry import ENVIRONMENTS, PLANTS, SENSORS
from ..robot.model import RobotModel
from ..simulation.limits import Limits, TorqueMode
from ..simulation.sensors import SensorSpec
from .base import Int, KeyedValueError, Live, PosFloat, Seed, Spec, omit_defaults
from .compensator import CompensatorSpec, NoCompensation, default_type
from .controller import ControllerSpec
from .plant import Payload, Perturbation, PlantChoice, Robot, Wall
from .references import Line, Ramp
from .rehearsal import Rehearsal
from .task import Task

__all__ = ["Case", "Experiment", "MAX_SUBSTEPS", "Simulation"]


MAX_SUBSTEPS = 1000


class Simulation(Spec):
    """Duration, control period, integration and the bounds checked every cycle."""

    _key: ClassVar[str] = "simulation"
    duration: PosFloat
    control_period: PosFloat = 0.001
    integration_step: PosFloat | None = None
    integrator: Integrator = "rk4"
    torque_limit: TorqueMode = "none"
    limits: Limits = Limits()
    max_samples: Annotated[Int, Field(ge=1)] = 1_000_000
    eps_tolerance: PosFloat = 0.1

    @model_validator(mode="after")
    def _steps(self) -> Simulation:
        h = self.integration_step or self.control_period
        ratio = self.control_period / h
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise KeyedValueError("integration_step", f"control_period {self.control_period:g} "
                                  f"s is not a whole multiple of integration_step {h:g} s")
        if ratio > MAX_SUBSTEPS + 0.5:
            raise KeyedValueError("integration_step", f"{h:g} s gives {ratio:.0f} integration "
                                  f"steps per control period (at most {MAX_SUBSTEPS})")
        if self.duration < self.control_period:
            raise KeyedValueError("duration", f"{self.duration:g} s is shorter than one "
                                  f"control period ({self.control_period:g} s)")
        n = self.duration / self.control_period
        if n > self.max_samples:
            raise KeyedValueError("duration", f"{self.duration:g} s at a control period of "
                                  f"{self.control_period:g} s is {n:.3g} samples, more than "
                                  f"max_samples = {self.max_samples}; raise "
                                  "simulation.max_samples if you mean it (each sample keeps "
                                  "about 0.5 kB of log in memory)")
        return self

    @property
    def substeps(self) -> int:
        """Integration steps per control period."""
        return max(1, round(self.control_period / (self.integration_step or self.control_period)))

    @property
    def n_samples(self) -> int:
        """Control samples in the run."""
        return int(math.floor(self.duration / self.control_period + 1e-9))


class Case(Spec):
    """Everything one simulation needs (a config's base merged with a case's overrides).

    The sections are the API's types and the builder's only input. ``wall``,
    ``plant``, ``compensator`` and ``sensors`` are choices of a registry
    (:mod:`hybrid_impedance.registry`), validated by the chosen entry's type;
    ``sensors`` (:class:`~hybrid_impedance.simulation.sensors.SensorSpec` by
    default) is what stands between the plant and the controller: ideal by default.

    Attributes:
        name: the case's name (a run folder's file prefix).
        robot: the arm (:class:`Robot`; ``Robot.of(model)`` for a loaded one).
        estimate: the controller's model: a :class:`Perturbation` of the
            plant's, or a loaded :class:`RobotModel` with the same joints.
        wall: what the tool touches: a registered section (:class:`Wall`) or
            any :class:`~hybrid_impedance.plants.environments.Environment`.
        task: axes, gains, start, references, frame (:class:`Task`).
        simulation: duration, period, integration, limits (:class:`Simulation`).
        plant: the true arm's engine (:class:`PlantChoice`, or a plug-in's section).
        compensator: Φ (:class:`NoCompensation`, :class:`NeuralNetwork`, or a plug-in's).
        sensors: between the plant and the controller (a registered section).
        payload: an unmodelled payload the tool takes mid-run (:class:`Payload`;
            None, the default: none).
        controller: the passivity layers (:class:`~.controller.ControllerSpec`; both off
            by default).
        seed: of every random draw that names no seed of its own.
        rehearsal: which uncompensated run a compensator that learns or
            identifies off-line is given (:class:`Rehearsal`; default ``paper``:
            the scored point's own, the paper's procedure).
    """

    name: str = "case"
    robot: Robot
    estimate: Annotated[Perturbation | RobotModel,
                        Live(Perturbation, (RobotModel,))] = Perturbation()
    wall: Annotated[Wall | Spec | Environment, ENVIRONMENTS.choice(Environment)]
    task: Task
    simulation: Simulation
    plant: Annotated[PlantChoice | Spec, PLANTS.choice()] = PlantChoice()
    compensator: CompensatorSpec = NoCompensation()
    sensors: Annotated[SensorSpec | Spec, SENSORS.choice()] = SensorSpec()
    seed: Seed = 0
    payload: Payload | None = None
    controller: ControllerSpec = ControllerSpec()
    rehearsal: Rehearsal = Rehearsal()

    @field_validator("compensator", mode="before")
    @classmethod
    def _default_compensator(cls, v: Any) -> Any:
        return default_type(v)

    @model_validator(mode="after")
    def _payload_in_run(self) -> Case:
        if self.payload is not None:
            sim = self.simulation
            last = (sim.n_samples - 1) * sim.control_period
            if self.payload.at > last + 1e-9 * sim.control_period:
                raise KeyedValueError("payload.at", f"{self.payload.at:g} s is not inside the "
                                      f"run: its last control sample is at {last:g} s "
                                      f"(simulation.duration {sim.duration:g} s)")
        return self

    @model_validator(mode="after")
    def _actuation_in_run(self) -> Case:
        act = getattr(self.plant, "actuation", None)
        if isinstance(act, ActuationSpec):
            sim = self.simulation
            try:
                act.check(float(sim.control_period), sim.n_samples)
            except ParameterError as exc:
                raise KeyedValueError(f"plant.actuation.{exc.key}", exc.message) from None
        return self

    @model_serializer(mode="wrap")
    def _omit_ideal_sensors(self, handler: Any) -> Any:
        # ideal sensors, no payload, no layers, the paper's rehearsal: saved configs as before
        out = omit_defaults(handler(self), self, "sensors", "payload", "controller", "rehearsal")
        sensors = out.get("sensors") if isinstance(out, dict) else None
        if isinstance(sensors, dict) and sensors.get(SENSORS.tag) == SENSORS.default:
            sensors.pop(SENSORS.tag)  # the built-in sensors' tag: saved configs as before
        return out

    @property
    def serialisable(self) -> bool:
        """Whether every section has a YAML form (no live object in it).

        Not with an arm not loaded from a file, an estimate model, an
        environment object, a plant factory, or references with ``sample()``.
        """
        return bool(self.robot.urdf) and isinstance(self.estimate, Perturbation) \
            and not isinstance(self.wall, Environment) \
            and isinstance(getattr(self.plant, "engine", ""), str) \
            and isinstance(self.task.motion, Line | None) \
            and isinstance(self.task.force, Ramp | None)

    def uncompensated_key(self) -> str:
        """The same case without compensation, as a key (its run is shared)."""
        # a live object (a user's plant factory, estimate model) counts by identity
        d = self.model_dump(mode="json", exclude={"name", "compensator", "rehearsal"},
                            fallback=lambda v: f"<{type(v).__name__} at {id(v):#x}>")
        return json.dumps(d, sort_keys=True)


class Experiment(Spec):
    """A config file: a base case, named cases and reference numbers to compare with.

    Each case is its overrides merged on the base.

    Attributes:
        overrides: each case's overrides as given (saved as given, so a saved
            config reads like the file it came from).
    """

    name: str
    base: Case
    cases: dict[str, Case]
    overrides: dict[str, dict] = {}
    compare: dict[str, dict[str, float]] = {}
    source: Path | None = None

    @property
    def raw(self) -> dict:
        """The resolved config as a plain mapping (``config.resolved.yaml``)."""
        raw = dict(self.base.model_dump(mode="json"), cases=self.overrides,
                   compare=self.compare)
        raw["name"] = self.name
        return raw

    def hash(self) -> str:
        """SHA-256 of the resolved config (stable key order)."""
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True).encode()).hexdigest()
