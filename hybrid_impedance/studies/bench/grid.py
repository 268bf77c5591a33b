"""The benchmark's grid: arms × scenarios × variants × seeds, each point every compensator.

A *point* is (arm, scenario, variant, seed); its cases are the compensators, so
the uncompensated run is shared and doubles as the network's off-line training
data (as a sweep point's cases do). A point's config is the arm config's
mapping with the variant's overrides merged on the base
(:func:`~hybrid_impedance.schema.config.merge`), ``seed: s``, the seed's model
perturbation as the ``estimate`` (it replaces the arm config's own), and one
case per compensator whose ``compensator`` section is the frozen gains file's
(``hybrid_impedance/studies/bench/gains.yaml``). Every point's config is validated when
the grid is built, before anything runs.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError
from ...registry import COMPENSATORS, SCENARIOS
from ...schema.config import merge, parse_config, resolve_config
from ...schema.yaml import load_yaml
from .layers import with_layers
from .scenarios import ArmFacts, arm_facts, scenario_spec, variants

__all__ = ["DEFAULT_ARMS", "DEFAULT_REHEARSAL", "DEFAULT_SEEDS", "ENGINES", "GAINS_FILE",
           "MAX_SEEDS", "QUICK_DURATION", "REHEARSAL_MODES", "TUNING_KEY", "Arm", "Grid",
           "ModelError", "Point", "SeedStreams", "build_grid", "draw_model_error",
           "gains_section", "load_arm", "load_gains", "load_tuning", "perturbation",
           "perturbed_config", "seed_streams"]

#: The shipped arm configs the benchmark runs by default.
DEFAULT_ARMS = ("paper", "ur5_wall", "panda_wall")
#: The plant engines that simulate an arm (``--engine``).
ENGINES = ("pinocchio", "mujoco")
#: The modes ``--rehearsal`` accepts (:class:`~hybrid_impedance.schema.rehearsal.Rehearsal`).
REHEARSAL_MODES = ("fair", "paper")
#: The benchmark's rehearsal (issue 26 item 3): ``fair``, another reference and seed on the
#: same plant, shared by every compensator that learns or identifies off-line and never the
#: scored run. ``paper`` (``--rehearsal paper``) is the paper's procedure (configs/paper.yaml's).
DEFAULT_REHEARSAL = "fair"
#: The frozen gains: per compensator name, its ``compensator`` section.
GAINS_FILE = Path(__file__).with_name("gains.yaml")
#: ``--quick``: the runs' length, s (a smoke test, not a measurement).
QUICK_DURATION = 1.0


#: The gains file's record of how it was tuned (not a compensator: no name starts with ``_``).
TUNING_KEY = "_tuning"


def _gains_file(path: str | Path | None) -> dict:
    data = load_yaml(Path(path) if path is not None else GAINS_FILE) or {}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError("gains", "the gains file must map compensator names to sections")
    return data


def load_gains(path: str | Path | None = None) -> dict[str, dict]:
    """The gains file (default :data:`GAINS_FILE`): compensator name → its section."""
    return {k: v for k, v in _gains_file(path).items() if k != TUNING_KEY}


def load_tuning(path: str | Path | None = None) -> dict:
    """The gains file's tuning record (:data:`TUNING_KEY`: seeds, scenario, settings) or {}."""
    return dict(_gains_file(path).get(TUNING_KEY) or {})


def gains_section(name: str, gains: dict[str, dict]) -> dict:
    """The ``compensator`` section of ``name``: the gains file's, or ``{type: name}``."""
    return copy.deepcopy(gains.get(name, {"type": name}))


#: Default number of seeds (``--seeds``): 20 pairs give the signed-rank test an exact
#: two-sided p down to 2 / 2^20 (five could never go below 0.0625).
DEFAULT_SEEDS = 20
#: Seeds the benchmark may use: 0 … MAX_SEEDS − 1. Gain tuning (:mod:`.tune`) draws its
#: seeds at and above this, so tuned gains are never scored on their own seeds.
MAX_SEEDS = 1000


@dataclass(frozen=True)
class SeedStreams:
    """The independent random streams of one benchmark seed.

    Attributes:
        seed: the benchmark's seed index (the ``seed`` column).
        model: the stream of the model error and the plant's perturbation
            (:func:`draw_model_error`).
        sensors: the seed of the sensors' noise (``sensors.seed``).
        network: the case's ``seed``: the network's initial weights and every
            other draw that names no seed of its own.
    """

    seed: int
    model: np.random.SeedSequence
    sensors: int
    network: int


def seed_streams(seed: int) -> SeedStreams:
    """Seed ``seed``'s three streams: ``numpy.random.SeedSequence(seed).spawn(3)``.

    Children 0, 1 and 2 are the model error's, the sensors' and the network's;
    the sensors' and the network's are the first 32-bit word of their child's
    state (a config's seeds are integers). Spawned children are independent
    streams (numpy's SeedSequence hashes the parent entropy with the child
    index), so changing how many numbers one stream draws moves no other.
    """
    model, sensors, network = np.random.SeedSequence(seed).spawn(3)
    return SeedStreams(seed, model, int(sensors.generate_state(1)[0]),
                       int(network.generate_state(1)[0]))


@dataclass(frozen=True)
class ModelError:
    """One seed's deviations: the controller's model and the plant's unknowns.

    Attributes:
        estimate: the ``estimate`` section (controller's inertial model):
            ``mass_scale``, ``com_scale``, ``inertia_scale``, each a factor or
            one per joint body.
        friction: (2, n) factors of the plant's viscous (row 0) and Coulomb
            (row 1) joint friction coefficients, or None (nominal).
        wall: factor of the wall's stiffness (Ke1 and Ke2, or K), 1 nominal.
        mu: factor of the wall's Coulomb coefficient (``wall.friction``), 1 nominal.
    """

    estimate: dict[str, Any]
    friction: np.ndarray | None
    wall: float
    mu: float = 1.0


def draw_model_error(seed: int, n: int, error: float = 0.2) -> ModelError:
    """Seed ``seed``'s model error and plant perturbation, each factor in [1 − error, 1 + error].

    Seed 0 is the paper's "deviations of 20 % in all the terms": every mass,
    centre of mass and inertia of the controller's model times 1 + error, the
    plant nominal (so seed 0 is configs/paper.yaml's own run on the paper arm).
    Seed s ≥ 1 draws from its model stream (:func:`seed_streams`), uniformly
    and independently, per joint body one factor each of the mass, the
    centre-of-mass vector and the rotational inertia about the centre of mass
    (a (3, n) draw), then per joint one factor each of the plant's viscous and
    Coulomb friction (2, n), then one factor of the wall's stiffness, then one
    of the wall's Coulomb coefficient μ (so μ = 0 stays 0).

    Physical consistency: a body's spatial inertia is valid when m > 0 and the
    rotational inertia about the centre of mass is positive definite and
    meets the triangle inequalities; a positive factor keeps both, whatever
    the centre of mass (the parallel-axis term is built from the scaled m and
    c), so every drawn model is a physical body
    (:meth:`~hybrid_impedance.robot.model.RobotModel.perturbed` checks it).
    """
    if seed == 0:
        return ModelError({"mass_scale": 1.0 + error, "com_scale": 1.0 + error,
                           "inertia_scale": 1.0 + error}, None, 1.0)
    rng = np.random.default_rng(seed_streams(seed).model)
    body = rng.uniform(1.0 - error, 1.0 + error, size=(3, n))
    friction = rng.uniform(1.0 - error, 1.0 + error, size=(2, n))
    wall = float(rng.uniform(1.0 - error, 1.0 + error))
    mu = float(rng.uniform(1.0 - error, 1.0 + error))
    est = {k: [float(v) for v in row] for k, row in
           zip(("mass_scale", "com_scale", "inertia_scale"), body, strict=True)}
    return ModelError(est, friction, wall, mu)


def perturbation(seed: int, n: int, error: float = 0.2) -> dict[str, Any]:
    """A seed's controller model error, an ``estimate`` section (:func:`draw_model_error`)."""
    return draw_model_error(seed, n, error).estimate


def _scaled(value: Any, factors: np.ndarray) -> list[float]:
    """A friction coefficient (scalar or per joint) times per-joint factors."""
    base = np.broadcast_to(np.asarray(value, dtype=float), factors.shape)
    return [float(v) for v in base * factors]


def perturbed_config(data: dict, seed: int, n: int, error: float) -> dict:
    """A point's config mapping with seed ``seed``'s streams and model error applied.

    Writes ``estimate`` (replacing the arm config's), ``seed`` (the network's
    stream) and ``sensors.seed`` (the sensors'); for seed ≥ 1 scales the
    plant's ``robot.friction`` coefficients, the wall's stiffness keys
    (``Ke1``/``Ke2`` or ``K``, on the plane, cylinder or stepped wall alike)
    and its Coulomb ``friction`` μ by the drawn factors. A Mills–Lockhorst
    wall stiffened past what the integration step resolves gets a finer step
    (see :func:`_wall_step`).
    Seed 0 keeps the plant, the case seed 0 and the sensors' own default.
    """
    me = draw_model_error(seed, n, error)
    cfg = copy.deepcopy(data)
    cfg["estimate"] = me.estimate
    if seed == 0:
        cfg["seed"] = 0
        return cfg
    st = seed_streams(seed)
    cfg["seed"] = st.network
    sensors = cfg.get("sensors")
    cfg["sensors"] = dict(sensors if isinstance(sensors, dict) else {}, seed=st.sensors)
    robot = cfg.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("friction"), dict) \
            and me.friction is not None:
        fr = dict(robot["friction"])
        for row, key in enumerate(("viscous", "coulomb")):
            if key in fr:
                fr[key] = _scaled(fr[key], me.friction[row])
        cfg["robot"] = dict(robot, friction=fr)
    wall = cfg.get("wall")
    if isinstance(wall, dict):
        wall = dict(wall)
        for key in ("Ke1", "Ke2", "K"):
            if key in wall:
                wall[key] = float(wall[key]) * me.wall
        if "friction" in wall:
            wall["friction"] = float(wall["friction"]) * me.mu
        cfg["wall"] = wall
        _wall_step(cfg)
    return cfg


def _wall_step(cfg: dict) -> None:
    """A finer integration step when a Mills–Lockhorst wall's state outruns it (λ h > 1).

    As the ``stiffness`` scenario does (eq 9: the wall's internal state relaxes
    at λ = K_e2 / B_e): on the Pinocchio plant with explicit RK4, h ≤ 1 / λ,
    so the step becomes control_period / ceil(λ · control_period) when the
    current step is coarser. MuJoCo's wall is a spring-damper (no such state).
    """
    wall, plant = cfg["wall"], cfg.get("plant") or {}
    engine = plant.get("engine", "pinocchio") if isinstance(plant, dict) else None
    if engine != "pinocchio" or "Ke2" not in wall or "Be" not in wall:
        return
    sim = dict(cfg.get("simulation") or {})
    dt = float(sim.get("control_period", 0.001))
    h = float(sim.get("integration_step") or dt)
    need = math.ceil(dt * float(wall["Ke2"]) / float(wall["Be"]) - 1e-9)
    if need > round(dt / h):
        sim["integration_step"] = dt / need
        cfg["simulation"] = sim


@dataclass(frozen=True)
class Arm:
    """One arm config of the grid.

    Attributes:
        label: its ``name`` (or the file's stem): the ``arm`` column.
        path: the config file.
        data: its mapping without ``cases`` and ``compare`` (with ``--engine``'s
            ``plant.engine`` written in).
        facts: what the scenarios read of it.
    """

    label: str
    path: Path
    data: dict
    facts: ArmFacts


@dataclass(frozen=True)
class Point:
    """One point: (arm, scenario, variant, seed) and the config its cases run."""

    index: int
    arm: str
    scenario: str
    variant: str
    values: dict
    seed: int
    config: dict
    base_dir: str
    cost: float  # an estimate of its run time, to start the longest first

    @property
    def key(self) -> str:
        """``arm/scenario/variant/s<seed>`` (the variant ``-`` when it has no label)."""
        return f"{self.arm}/{self.scenario}/{self.variant or '-'}/s{self.seed}"

    @property
    def file_key(self) -> str:
        """The key as a file name (``traces/<file_key>.npz``)."""
        return "".join(c if c.isalnum() or c in "-_.+" else "_" for c in
                       self.key.replace("/", "__"))

    def describe(self) -> dict:
        """The point's columns: arm, scenario, variant, values, seed."""
        return {"arm": self.arm, "scenario": self.scenario, "variant": self.variant,
                "values": dict(self.values), "seed": self.seed}


@dataclass
class Grid:
    """The benchmark's points and what they were made from (:func:`build_grid`)."""

    arms: list[Arm]
    scenarios: list[str]
    compensators: list[str]
    seeds: int
    error: float
    engine: str | None
    quick: bool
    duration: float | None
    gains: dict[str, dict]
    points: list[Point] = field(default_factory=list)
    first_seed: int = 0
    rehearsal: str = DEFAULT_REHEARSAL

    def description(self) -> dict:
        """Plain data that identifies the grid (the journal's header)."""
        return {"arms": {a.label: {"path": str(a.path), "config": a.data} for a in self.arms},
                "scenarios": self.scenarios, "compensators": self.compensators,
                "seeds": self.seeds, "first_seed": self.first_seed, "error": self.error,
                "engine": self.engine, "rehearsal": self.rehearsal,
                "quick": self.quick, "duration": self.duration,
                "gains": {c: gains_section(c, self.gains) for c in self.compensators},
                "points": [p.key for p in self.points]}

    def hash(self) -> str:
        """SHA-256 of :meth:`description` (and so of every point's config)."""
        blob = json.dumps({"grid": self.description(),
                           "configs": [p.config for p in self.points]},
                          sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()

    @property
    def runs(self) -> int:
        """Points × compensators."""
        return len(self.points) * len(self.compensators)

    def summary(self) -> str:
        """The grid's size, one line per arm and scenario, and the total."""
        lines = []
        for arm in self.arms:
            for s in self.scenarios:
                pts = [p for p in self.points if p.arm == arm.label and p.scenario == s]
                nv = len({p.variant for p in pts})
                lines.append(f"{arm.label:>12}  {s:<12} {nv} variant(s) × {self.seeds} seed(s) "
                             f"= {len(pts)} point(s)")
        lines.append(f"{len(self.points)} point(s) × {len(self.compensators)} compensator(s) "
                     f"({', '.join(self.compensators)}) = {self.runs} run(s)")
        return "\n".join(lines)

    def payload(self, point: Point) -> dict:
        """Plain data a worker needs to run a point (see :func:`.runner.run_bench_point`)."""
        return {"point": point.index, "key": point.key, "name": point.file_key,
                "config": point.config, "base_dir": point.base_dir,
                "cases": list(self.compensators)}


def load_arm(arg: str, engine: str | None = None, duration: float | None = None) -> Arm:
    """An arm config by shipped name or path; ``engine`` forces its plant engine.

    ``duration`` (s) shortens its runs to at most that: the scenarios then see
    the shortened run (its reference's end, its half-time), so that a quick
    grid's events (a payload, a step) still happen inside it.

    Raises:
        ConfigError: no such file or shipped name (lists them), an invalid
            config, or a plant that is not a simulator (a real robot's).
    """
    try:
        path = resolve_config(arg, "config")
    except ConfigError as exc:
        msg = str(exc).split(": ", 1)[-1].replace("hic-run --list", "hic-bench --list")
        raise ConfigError("--arms", msg) from None
    raw = load_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError("--arms", f"{arg}: the config must be a mapping")
    data = {k: v for k, v in raw.items() if k not in ("cases", "compare")}
    label = str(data.get("name") or path.stem)
    own = (data.get("plant") or {}).get("engine", "pinocchio") \
        if isinstance(data.get("plant", {}), dict) else None
    if own not in ENGINES:
        raise ConfigError("--arms", f"arm '{label}' ({path}): plant.engine {own!r} is not a "
                          f"simulator; the benchmark simulates the arm "
                          f"({' or '.join(ENGINES)})")
    if engine is not None and engine != own:
        data = merge(data, {"plant": {"engine": engine}})
    if duration is not None:
        sim = dict(data.get("simulation") or {})
        sim["duration"] = min(duration, float(sim.get("duration", duration)))
        data["simulation"] = sim
    try:
        base = parse_config(dict(data, cases={"base": {}}), path.parent, name=label)
        facts = arm_facts(base.base)
    except ConfigError as exc:
        raise ConfigError("--arms", f"arm '{label}' ({path}): {exc}") from None
    return Arm(label, path, data, facts)


def _check_engine(name: str, spec: Any, engine: str | None) -> None:
    need = getattr(spec, "engine", None)
    if engine is not None and need is not None and need != engine:
        reason = getattr(spec, "engine_reason", None) or getattr(spec, "summary", "") \
            or "it sets the engine itself"
        raise ConfigError("--engine", f"scenario '{name}' needs plant.engine {need} "
                          f"({reason}); --engine {engine} cannot model it")


def _cost(config: dict, facts: ArmFacts, engine: str | None) -> float:
    """A point's run time, roughly: samples × a per-joint cost, MuJoCo's larger."""
    sim = config.get("simulation", {})
    samples = float(sim.get("duration", facts.duration)) / float(sim.get("control_period",
                                                                         0.001))
    plant = config.get("plant") or {}
    slow = 2.0 if (plant.get("engine") if isinstance(plant, dict) else engine) == "mujoco" \
        else 1.0
    return samples * (1.0 + 0.3 * facts.n) * slow


def build_grid(arms: list[str] | None = None, scenarios: list[str] | None = None,
               compensators: list[str] | None = None, seeds: int = DEFAULT_SEEDS, *,
               error: float = 0.2, engine: str | None = None, quick: bool = False,
               duration: float | None = None, gains: dict[str, dict] | None = None,
               validate: bool = True, first_seed: int = 0,
               layers: list[str] | None = None, rehearsal: str = DEFAULT_REHEARSAL) -> Grid:
    """Every point of the benchmark, validated.

    Args:
        arms: arm configs (shipped names or paths; default :data:`DEFAULT_ARMS`).
        scenarios: registered scenario names (default: all).
        compensators: registered compensator names (default: all).
        seeds: how many seeds: first_seed … first_seed + seeds − 1 (``--quick``: 1).
        error: the model error of the seeds' perturbations (:func:`perturbation`).
        engine: force this plant engine on every arm (``--engine``).
        quick: the smoke grid: one seed, each scenario's first and last variant,
            runs of :data:`QUICK_DURATION` s (or shorter when the variant's are).
        duration: every run's length, s (overrides ``quick``'s).
        gains: the gains mapping (default: :func:`load_gains`).
        validate: parse every point's config now.
        first_seed: the first seed: 0 for the benchmark (whose seeds stay below
            :data:`MAX_SEEDS`), :data:`MAX_SEEDS` or above for gain tuning
            (:mod:`.tune`), so the two never share a seed.
        layers: ``--controller-option`` values (:mod:`.layers`): every compensator
            again as ``<name>+<suffix>`` with those passivity layers on.
        rehearsal: ``rehearsal.mode`` of every point (``--rehearsal``): ``fair`` (the
            default, :data:`DEFAULT_REHEARSAL`) or ``paper``; it replaces an arm
            config's own mode (its other rehearsal keys stay) and is part of the
            grid's description and hash, so a resumed run cannot mix the two.

    Raises:
        UnknownChoiceError: an unknown compensator or scenario (lists the names).
        ConfigError: an unknown or unusable arm, a scenario the engine cannot
            model, a bad seed count, or a point whose config does not validate
            (one line naming the point and the key).
    """
    if engine is not None and engine not in ENGINES:
        raise ConfigError("--engine", f"unknown engine '{engine}'; valid: {', '.join(ENGINES)}")
    if seeds < 1:
        raise ConfigError("--seeds", f"must be at least 1, got {seeds}")
    if first_seed < 0 or (first_seed < MAX_SEEDS < first_seed + seeds):
        raise ConfigError("--seeds", f"seeds {first_seed}-{first_seed + seeds - 1} cross "
                          f"{MAX_SEEDS}: the benchmark's seeds are below {MAX_SEEDS}, the gain "
                          "tuning's at or above it")
    if not 0 < error < 1:
        raise ConfigError("--error", f"must be in (0, 1), got {error}")
    if rehearsal not in REHEARSAL_MODES:
        raise ConfigError("--rehearsal", f"unknown mode '{rehearsal}'; valid: "
                          f"{', '.join(REHEARSAL_MODES)}")
    comps = list(compensators) if compensators else list(COMPENSATORS.names())
    for c in comps:
        COMPENSATORS.entry(c)
    names = list(scenarios) if scenarios else list(SCENARIOS.names())
    specs = {}
    for s in names:
        SCENARIOS.entry(s)
        specs[s] = scenario_spec(s)
        _check_engine(s, specs[s], engine)
    gains = load_gains() if gains is None else gains
    seeds = 1 if quick else seeds
    length = duration if duration is not None else QUICK_DURATION if quick else None
    arm_list = [load_arm(a, engine, length) for a in (arms or DEFAULT_ARMS)]
    labels = [a.label for a in arm_list]
    if len(set(labels)) != len(labels):
        raise ConfigError("--arms", f"two arms have the same name: {', '.join(labels)}")
    cases = with_layers({c: {"compensator": gains_section(c, gains)} for c in comps}, layers)
    grid = Grid(arm_list, names, list(cases), seeds, error, engine, quick, length, gains,
                first_seed=first_seed, rehearsal=rehearsal)
    for arm in arm_list:
        for s in names:
            vs = variants(specs[s], arm.facts)
            if quick and len(vs) > 2:
                vs = [vs[0], vs[-1]]
            for v in vs:
                data = merge(merge(arm.data, v.overrides), {"rehearsal": {"mode": rehearsal}})
                if length is not None:
                    sim = dict(data.get("simulation") or {})
                    sim["duration"] = min(length, float(sim.get("duration", length)))
                    data["simulation"] = sim
                for seed in range(first_seed, first_seed + seeds):
                    cfg = dict(perturbed_config(data, seed, arm.facts.n, error),
                               cases=copy.deepcopy(cases))
                    grid.points.append(Point(len(grid.points), arm.label, s, v.label,
                                             dict(v.values), seed, cfg, str(arm.path.parent),
                                             _cost(cfg, arm.facts, engine)))
    if validate:
        _validate(grid.points)
    return grid


def _validate(points: list[Point]) -> None:
    """Parse every point's config; raise the first error, naming the point.

    The first two seeds of each (arm, scenario, variant) are parsed whole (seed
    0's scalar estimate and nominal plant, a drawn seed's per-body estimate,
    scaled friction and wall and seeds); a later seed's config differs from
    the second's only in drawn numbers (positive factors, integer seeds),
    of which the estimate is validated alone (a full parse costs some 0.1 s a
    point).
    """
    from ...schema.plant import Perturbation

    first: dict[tuple[str, str, str], int] = {}
    for p in points:
        seen = first.setdefault((p.arm, p.scenario, p.variant), 0)
        first[(p.arm, p.scenario, p.variant)] = seen + 1
        try:
            if seen < 2:
                parse_config(p.config, p.base_dir, name=p.file_key)
            else:
                Perturbation.model_validate(p.config["estimate"])
        except (ConfigError, ValueError) as exc:
            msg = " ".join(str(exc).split())
            raise ConfigError("", f"point {p.key}: {msg}") from None
