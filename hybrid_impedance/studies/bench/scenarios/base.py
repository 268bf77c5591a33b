"""What a scenario is: a named transformation of an arm's case into one or more variants.

A scenario changes the surface, the reference, the engine or the plant of an
arm config's case, never the controller's gains: it returns config overrides
(YAML form) that the benchmark merges on every compensator's case. Its section
type (a :class:`~hybrid_impedance.schema.base.Spec` with ``name:
Literal["<name>"]`` and its options) and its factory ``(spec, arm) ->
list[Variant]`` are an :class:`~hybrid_impedance.registry.Entry` of
:data:`~hybrid_impedance.registry.SCENARIOS`; another package registers its own
through the entry-point group ``hybrid_impedance.scenarios``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ....errors import ConfigError
from ....schema import Case
from ....schema.base import Spec

__all__ = ["PAPER_REACH", "ArmFacts", "ScenarioSpec", "Variant", "arm_facts", "law_keys",
           "plane_wall", "vec"]

#: The paper's arm's reach, m (two links of 0.432 m): lengths of a scenario are the
#: paper's for arms up to this size and scaled with the reach above it.
PAPER_REACH = 0.864


class ScenarioSpec(Spec):
    """Base of a scenario's section: its ``name`` (the registry's tag) and options.

    Class attributes:
        engine: the plant engine the scenario needs (it sets it), or None: it
            runs on the arm config's own engine (``pinocchio`` or ``mujoco``).
        engine_reason: what ``engine`` models that the others do not (for the
            refusal's message).
        summary: one line for ``hic-bench --list`` and the docs.
    """

    name: str
    engine: ClassVar[str | None] = None
    engine_reason: ClassVar[str] = ""
    summary: ClassVar[str] = ""


@dataclass(frozen=True)
class Variant:
    """One run setting of a scenario.

    Attributes:
        label: tells the variants of one scenario apart (``""`` when it has one;
            ``"1e+05"`` for a wall stiffness); the benchmark's ``variant`` column.
        overrides: config mapping (YAML form) merged on the arm's base case, as
            a case's overrides are (:func:`hybrid_impedance.schema.config.merge`).
        values: the variant's parameters as plain numbers (columns of the table).
    """

    label: str
    overrides: dict[str, Any]
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class ArmFacts:
    """What a scenario may read of an arm config's base case, in world coordinates.

    Attributes:
        case: the validated base case (the arm config merged with nothing).
        engine: its plant engine.
        n: joints.
        reach: m, the sum of the distances from joint to joint and from the
            last joint to the tool at the neutral posture (an upper bound of
            the reach).
        moving_mass: kg, the mass of every body a joint moves (the tool's included).
        p_start: (3,) the tool's start point, world, m (on the surface).
        p_end: (3,) where the motion reference ends, world, m.
        slide: (3,) unit direction of the slide, in the surface's plane (world);
            the task x axis when the reference does not move.
        slide_length: m, the slide's length along ``slide`` (0 when it holds).
        normal: (3,) the surface's outward unit normal at the start (world).
        R_world_task: (3, 3) the task frame the controller assumes.
        p_world_task: (3,) its origin, world, m.
        duration: s, the run's length.
    """

    case: Case
    engine: str
    n: int
    reach: float
    moving_mass: float
    p_start: np.ndarray
    p_end: np.ndarray
    slide: np.ndarray
    slide_length: float
    normal: np.ndarray
    R_world_task: np.ndarray
    p_world_task: np.ndarray
    duration: float

    @property
    def scale(self) -> float:
        """Lengths of the paper's scenarios times this: 1 up to the paper's reach."""
        return max(1.0, self.reach / PAPER_REACH)

    def frame(self) -> dict[str, Any]:
        """The controller's task frame as a ``task.frame`` override (YAML form)."""
        return {"task": {"frame": {"rotation": self.R_world_task.tolist(),
                                   "position": self.p_world_task.tolist()}}}


def plane_wall(arm: ArmFacts, scenario: str) -> dict[str, Any]:
    """The arm config's wall section in YAML form, which must be a plane :class:`~...spec.Wall`.

    Raises:
        ConfigError: on ``wall``, naming the scenario, when the wall is another
            surface or an environment object.
    """
    from ....schema import Wall

    wall = arm.case.wall
    if not isinstance(wall, Wall):
        raise ConfigError("wall", f"scenario '{scenario}' transforms a plane wall (wall.model "
                          f"mills_lockhorst or kelvin_voigt); the arm config's wall is a "
                          f"{type(wall).__name__}")
    return wall.model_dump(mode="json")


def law_keys(wall: dict[str, Any]) -> dict[str, Any]:
    """A plane wall section's contact law as a surface's keys (``law``, its parameters, μ)."""
    law = wall.get("model", "mills_lockhorst")
    keys = ("Ke1", "Ke2", "Be") if law == "mills_lockhorst" else ("K", "B", "contact_offset")
    return {"law": law, **{k: wall[k] for k in keys}, "friction": wall.get("friction", 0.0)}


def vec(v: Any) -> list[float]:
    """A vector in YAML form (plain floats)."""
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


def _reach(robot) -> float:
    """Sum of joint-to-joint and last-joint-to-tool distances at the neutral posture, m."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)
    total = 0.0
    j = model.frames[robot.tool_id].parentJoint
    p_prev = data.oMf[robot.tool_id].translation
    while j > 0:
        p = data.oMi[j].translation
        total += float(np.linalg.norm(p_prev - p))
        p_prev, j = p, model.parents[j]
    return total


def arm_facts(case: Case) -> ArmFacts:
    """The :class:`ArmFacts` of an arm config's base case (builds it once).

    Raises:
        ConfigError: the case's surface is not a plane with a normal (a scenario
            transforms a plane wall), or its engine is not a simulator.
    """
    from ....experiment.build import build_case

    engine = getattr(case.plant, "engine", None)
    if engine not in ("pinocchio", "mujoco"):
        raise ConfigError("plant.engine", f"the benchmark simulates the arm; plant.engine "
                          f"{engine!r} is not a simulator (use pinocchio or mujoco)")
    sc = build_case(case)
    wall = sc.environment
    if not (hasattr(wall, "normal") and hasattr(wall, "point")):
        raise ConfigError("wall", f"a benchmark arm config needs a plane wall; "
                          f"{type(wall).__name__} has no normal")
    normal = np.asarray(wall.normal, dtype=float)
    pos = sc.reference.p
    p_start, p_end = np.array(pos[0], dtype=float), np.array(pos[-1], dtype=float)
    d = p_end - p_start
    d -= normal * (normal @ d)
    length = float(np.linalg.norm(d))
    R_wt = np.asarray(sc.task.R_world_task, dtype=float)
    slide = d / length if length > 1e-9 else R_wt[:, 0].copy()
    mass = float(sum(sc.robot.model.inertias[i].mass
                     for i in range(1, sc.robot.model.njoints)))
    return ArmFacts(case, str(engine), sc.robot.n, _reach(sc.robot), mass, p_start, p_end,
                    slide, length, normal, R_wt, np.asarray(sc.task.p_world_task, dtype=float),
                    case.simulation.duration)
