"""YAML configuration: schema, validation and loading (the only YAML-aware layer).

A config describes one experiment: an arm, its estimate, a wall, a task, the
simulation settings, and named cases. Each case is a set of overrides merged
into the base before validation, so any value can differ between cases.
Relative paths are relative to the config file.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

from .errors import ConfigError
from .task import AXIS_NAMES


def _no_bool(v: Any) -> Any:
    # YAML's yes/no/true/false would otherwise pass as 1.0/0.0 without a word,
    # and .nan would be reported as "not greater than 0".
    if isinstance(v, bool):
        raise ValueError(f"expected a number, got the boolean {v}")
    if isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v}")
    return v


_Num = Annotated[float, BeforeValidator(_no_bool)]
Vec3 = Annotated[list[Annotated[_Num, Field(allow_inf_nan=False)]],
                 Field(min_length=3, max_length=3)]
PosFloat = Annotated[_Num, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[_Num, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[_Num, Field(allow_inf_nan=False)]
Int = Annotated[int, BeforeValidator(_no_bool)]
Seed = Annotated[Int, Field(ge=0)]  # numpy's generators take non-negative seeds
Scale = PosFloat | Annotated[list[PosFloat], Field(min_length=1)]

ERD_PREFIX = "example-robot-data://"
MAX_SUBSTEPS = 1000


class KeyedValueError(ValueError):
    """A validator's error about a sub-key (``Kd[1]``) of the model being validated."""

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(message)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False)


class FrictionConfig(_Strict):
    """Joint friction of the plant only (the controller does not know it)."""

    viscous: NonNegFloat | list[NonNegFloat] = 0.0
    coulomb: NonNegFloat | list[NonNegFloat] = 0.0
    smoothing_velocity: PosFloat = 0.01


class RobotConfig(_Strict):
    urdf: str
    tool_frame: str
    package_dirs: list[str] = []
    locked_joints: list[str] = []
    q_lock: list[Finite] | None = None
    friction: FrictionConfig = FrictionConfig()


class EstimateConfig(_Strict):
    """The controller's model: the plant's inertial parameters scaled per body."""

    mass_scale: Scale = 1.0
    com_scale: Scale = 1.0
    inertia_scale: Scale = 1.0


class WallConfig(_Strict):
    type: Literal["mills_lockhorst"] = "mills_lockhorst"
    point: Vec3
    normal: Vec3
    tangent: Vec3 | None = None
    Ke1: PosFloat
    Ke2: PosFloat
    Be: PosFloat


class PoseConfig(_Strict):
    position: Vec3
    rpy: Vec3 | None = None


class StartConfig(PoseConfig):
    """The start pose; ``position`` lies on the wall, the tool starts ``standoff``
    metres in front of it along the wall's outward normal."""

    standoff: NonNegFloat = 0.0


class MotionConfig(_Strict):
    end: PoseConfig
    duration: PosFloat
    profile: Literal["cycloidal", "quintic"] = "cycloidal"
    start_time: NonNegFloat = 0.0
    check_reachable: bool = True  # IK along the simulated path; off to study reach limits


class ForceConfig(_Strict):
    """Desired force on each force axis, N (N·m on rotational axes)."""

    start: Finite | list[Finite] = 0.0
    end: Finite | list[Finite]
    duration: PosFloat
    profile: Literal["cycloidal", "quintic"] = "cycloidal"
    start_time: NonNegFloat = 0.0


class NullspaceConfig(_Strict):
    stiffness: NonNegFloat | list[NonNegFloat] = 10.0
    damping: NonNegFloat | list[NonNegFloat] = 2.0
    posture: list[Finite] | None = None


class SingularityConfig(_Strict):
    sigma_threshold: PosFloat = 0.05
    max_damping: NonNegFloat = 0.05


class TaskConfig(_Strict):
    force_axes: list[str]
    impedance_axes: list[str]
    Md: list[Finite]
    Kd: list[Finite]
    Bd: Literal["critical"] | list[Finite] = "critical"
    start: StartConfig
    seed_posture: list[Finite]
    motion: MotionConfig
    force: ForceConfig
    nullspace: NullspaceConfig | None = None
    singularity: SingularityConfig = SingularityConfig()

    @field_validator("force_axes", "impedance_axes")
    @classmethod
    def _axes(cls, v: list[str]) -> list[str]:
        for a in v:
            if a not in AXIS_NAMES:
                close = difflib.get_close_matches(a, AXIS_NAMES, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise ValueError(f"unknown axis '{a}'{hint}; valid: {', '.join(AXIS_NAMES)}")
        return v

    @model_validator(mode="after")
    def _sizes(self) -> TaskConfig:
        axes = self.force_axes + self.impedance_axes
        if not axes:
            raise ValueError("force_axes and impedance_axes are both empty")
        if len(set(axes)) != len(axes):
            raise ValueError(f"an axis is both force- and impedance-controlled: {axes}")
        m = len(axes)
        for name in ("Md", "Kd") + (() if self.Bd == "critical" else ("Bd",)):
            if len(getattr(self, name)) != m:
                raise ValueError(f"{name} has {len(getattr(self, name))} values for {m} "
                                 f"task axes {axes}")
        nf = len(self.force_axes)
        for name in ("start", "end"):
            v = getattr(self.force, name)
            if isinstance(v, list) and len(v) != nf:
                raise ValueError(f"force.{name} has {len(v)} values for {nf} force axes")
        self._positive_definite(axes, nf)
        return self

    def _positive_definite(self, axes: list[str], nf: int) -> None:
        """The target impedance (eq 10, 12) must be positive definite: Md > 0 and
        Bd > 0 on every axis, Kd > 0 on impedance axes (Kd ≥ 0 on force axes,
        where it only enters ``Bd: critical``)."""
        why = "the target impedance must be positive definite"
        for i, ax in enumerate(axes):
            md, kd = self.Md[i], self.Kd[i]
            if md <= 0:
                raise KeyedValueError(f"Md[{i}]", f"desired inertia {md:g} on axis '{ax}' is "
                                      f"not positive; {why}")
            if kd < 0:
                raise KeyedValueError(f"Kd[{i}]", f"negative stiffness {kd:g} on axis '{ax}'; "
                                      f"{why}")
            if kd == 0 and i >= nf:
                raise KeyedValueError(f"Kd[{i}]", f"zero stiffness on impedance axis '{ax}' "
                                      f"leaves its position error unrestored; {why}")
            if self.Bd == "critical":
                if kd == 0:
                    raise KeyedValueError("Bd", f"'critical' gives zero damping on force axis "
                                          f"'{ax}' because its Kd is 0; give Bd explicitly "
                                          "or a positive Kd (eq 10's damping bounds the "
                                          "approach speed)")
            elif self.Bd[i] <= 0:
                raise KeyedValueError(f"Bd[{i}]", f"damping {self.Bd[i]:g} on axis '{ax}' is "
                                      f"not positive; {why}")


class NNInitConfig(_Strict):
    """Initial weights: ``offline`` (trained on a run without compensation),
    ``random`` (seeded), or ``file`` (an .npz written by an earlier run)."""

    method: Literal["offline", "random", "file"] = "offline"
    epochs: Annotated[Int, Field(ge=1)] = 20
    seed: Seed | None = None  # None: the case's top-level ``seed``
    scale: PosFloat = 0.1
    file: str | None = None

    @model_validator(mode="after")
    def _file(self) -> NNInitConfig:
        if self.method == "file" and not self.file:
            raise ValueError("method 'file' needs 'file: path/to/weights.npz'")
        return self


class LearningConfig(_Strict):
    """The on-line update rule (``compensators.LearningRule``): the paper's
    ``backprop`` (default) or a bounded one with its parameter."""

    rule: Literal["backprop", "sigma_modification", "e_modification", "projection"] = \
        "backprop"
    sigma: NonNegFloat = 0.0
    nu: NonNegFloat = 0.0
    radius: NonNegFloat = 0.0


class CompensatorConfig(_Strict):
    type: Literal["none", "nn"] = "none"
    hidden: Annotated[Int, Field(ge=1)] = 10
    eta: PosFloat = 0.08
    alpha: Annotated[_Num, Field(ge=0, lt=1)] = 0.8
    init: NNInitConfig = NNInitConfig()
    learning: LearningConfig = LearningConfig()

    @model_validator(mode="after")
    def _learning(self) -> CompensatorConfig:
        from .compensators import LearningRule

        try:
            LearningRule(**self.learning.model_dump()).check_leakage(self.eta, self.alpha)
        except ConfigError as exc:
            raise KeyedValueError(exc.key.removeprefix("compensator."),
                                  str(exc).split(": ", 1)[1]) from exc
        return self

    @model_serializer(mode="wrap")
    def _omit_default_learning(self, handler):
        # the paper's rule leaves the resolved config (and its SHA-256) as before
        d = handler(self)
        if self.learning == LearningConfig() and isinstance(d, dict):
            d.pop("learning", None)
        return d


class LimitsConfig(_Strict):
    """Bounds checked every control cycle; crossing one stops the run (exit code 3).

    Defaults come from the URDF's ``<limit>`` tags; ``null`` turns a check off.
    """

    torque: PosFloat | list[PosFloat] | None = None       # N·m; None: the URDF's efforts
    velocity_factor: PosFloat | None = 1.0                # × the URDF's velocity limits
    position_margin: NonNegFloat | None = 0.0             # rad (m) beyond the URDF's limits
    torque_divergence_factor: PosFloat | None = 10.0      # × torque limit, on the command


class SimulationConfig(_Strict):
    duration: PosFloat
    control_period: PosFloat = 0.001
    integration_step: PosFloat | None = None
    integrator: Literal["rk4", "euler"] = "rk4"
    torque_limit: Literal["none", "saturate", "stop"] = "none"
    limits: LimitsConfig = LimitsConfig()
    max_samples: Annotated[Int, Field(ge=1)] = 1_000_000
    eps_tolerance: PosFloat = 0.1

    @model_validator(mode="after")
    def _steps(self) -> SimulationConfig:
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
        return max(1, round(self.control_period / (self.integration_step or self.control_period)))

    @property
    def n_samples(self) -> int:
        return int(math.floor(self.duration / self.control_period + 1e-9))


class EncoderConfig(_Strict):
    """Joint encoders (hybrid_impedance.sensors.EncoderSpec)."""

    counts_per_rev: Annotated[Int, Field(ge=1)] | None = None  # None: not quantized
    velocity: Literal["direct", "finite_difference"] = "direct"
    velocity_noise: NonNegFloat = 0.0                          # rad/s, σ


class ForceSensorConfig(_Strict):
    """The wrist F/T sensor (hybrid_impedance.sensors.ForceSensorSpec)."""

    noise: NonNegFloat = 0.0          # N, σ per force component
    torque_noise: NonNegFloat = 0.0   # N·m, σ per torque component
    bias: Vec3 = [0.0, 0.0, 0.0]      # N, world axes
    filter: Literal["none", "first_order", "butterworth"] = "none"
    cutoff: PosFloat | None = None    # Hz, below Nyquist (checked when built)
    order: Annotated[Int, Field(ge=1, le=8)] = 2


class AccelerationConfig(_Strict):
    """The estimator of the acceleration in ε (hybrid_impedance.estimators)."""

    estimator: Literal["ideal", "finite_difference", "filtered", "kalman"] = "ideal"
    method: Literal["butterworth", "savgol"] = "butterworth"
    cutoff: PosFloat = 50.0
    order: Annotated[Int, Field(ge=1, le=8)] = 2
    window: Annotated[Int, Field(ge=2)] = 15
    polyorder: Annotated[Int, Field(ge=1)] = 2
    jerk_psd: PosFloat = 1e4
    position_noise: PosFloat = 1e-5
    velocity_noise: PosFloat = 1e-3


class SensorsConfig(_Strict):
    """What the controller is given of the plant's state and wrench (default: ideal)."""

    encoder: EncoderConfig = EncoderConfig()
    force: ForceSensorConfig = ForceSensorConfig()
    delay: Annotated[Int, Field(ge=0)] = 0   # whole control samples
    acceleration: AccelerationConfig = AccelerationConfig()


class CaseConfig(_Strict):
    """Everything one simulation needs (the base merged with a case's overrides)."""

    name: str = "case"
    robot: RobotConfig
    estimate: EstimateConfig = EstimateConfig()
    wall: WallConfig
    task: TaskConfig
    simulation: SimulationConfig
    compensator: CompensatorConfig = CompensatorConfig()
    sensors: SensorsConfig = SensorsConfig()
    seed: Seed = 0


class ExperimentConfig(_Strict):
    """A config file: a base case, named overrides, and reference numbers to compare with."""

    name: str
    base: CaseConfig
    cases: dict[str, CaseConfig]
    compare: dict[str, dict[str, float]] = {}
    source: Path | None = None
    raw: dict = {}

    def hash(self) -> str:
        """SHA-256 of the resolved config (stable key order)."""
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True).encode()).hexdigest()


_CASE_KEYS = set(CaseConfig.model_fields)


def _clean_loc(loc: tuple) -> list:
    """A pydantic error location without its union-member tags (``float``, ``list[...]``)."""
    out = []
    for p in loc:
        if isinstance(p, int):
            out.append(p)
        elif not (p.startswith(("function-", "union[")) or p in ("float", "int", "str", "bool")
                  or "[" in p):
            out.append(p)
    return out


def _key(parts: list) -> str:
    key = ""
    for p in parts:
        key += f"[{p}]" if isinstance(p, int) else (f".{p}" if key else str(p))
    return key


def _pick_error(errors: list[dict]) -> dict:
    """The most specific error about the first offending key.

    A value like ``mass_scale: [1, -1]`` fails both members of ``float | list``;
    the list member's error (``mass_scale[1]``) says what is wrong, the float
    member's ("not a number") does not.
    """
    first = _clean_loc(errors[0]["loc"])
    same = [e for e in errors if _clean_loc(e["loc"])[:len(first)] == first]
    return max(same, key=lambda e: len(_clean_loc(e["loc"])))


def _format_error(err: dict, prefix: str) -> str:
    loc = _clean_loc(err["loc"])
    names = [p for p in loc if isinstance(p, str)]
    if err["type"] == "value_error":
        exc = (err.get("ctx") or {}).get("error")
        sub = getattr(exc, "key", None)
        key = _key(([prefix] if prefix else []) + loc)
        if sub:
            key = f"{key}.{sub}" if key else sub
        return f"{key}: {exc if exc is not None else err['msg']}"
    key = _key(([prefix] if prefix else []) + loc)
    if err["type"] == "extra_forbidden":
        valid: list[str] = []
        node: Any = CaseConfig
        for part in names[:-1]:
            field = getattr(node, "model_fields", {}).get(part)
            node = _model_of(field.annotation) if field is not None else None
            if node is None:
                break
        if node is not None and hasattr(node, "model_fields"):
            valid = list(node.model_fields)
        close = difflib.get_close_matches(names[-1], valid, n=1) if valid else []
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        return f"{key}: unknown key{hint}" + (f"; valid: {', '.join(valid)}" if valid else "")
    msg = err["msg"]
    if err["type"] == "missing":
        return f"{key}: required key is missing"
    got = err.get("input")
    shown = repr(got) if not isinstance(got, dict) else "a mapping"
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{key}: {msg} (got {shown})"


def _model_of(annotation):
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_of(arg)
        if found is not None:
            return found
    return None


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _resolve_paths(case: dict, base_dir: Path) -> dict:
    robot = case.get("robot")
    if not isinstance(robot, dict):
        return case

    def res(p):
        if not isinstance(p, str):
            return p
        if p.startswith(ERD_PREFIX):
            from .model import example_robot_data_path

            return str(example_robot_data_path(p[len(ERD_PREFIX):]))
        if p == "example-robot-data":
            from .model import example_robot_data_dir

            return str(example_robot_data_dir())
        return str((base_dir / os.path.expanduser(p)).resolve()) if not os.path.isabs(p) else p

    if "urdf" in robot:
        robot["urdf"] = res(robot["urdf"])
    if isinstance(robot.get("package_dirs"), list):
        robot["package_dirs"] = [res(p) for p in robot["package_dirs"]]
    comp = case.get("compensator")
    if isinstance(comp, dict) and isinstance(comp.get("init"), dict) \
            and isinstance(comp["init"].get("file"), str):
        comp["init"]["file"] = res(comp["init"]["file"])
    return case


def parse_config(data: Any, base_dir: str | os.PathLike = ".", source: Path | None = None,
                 name: str | None = None) -> ExperimentConfig:
    """Validate a config mapping (as loaded from YAML).

    Raises:
        ConfigError: one line naming the first offending key.
    """
    if not isinstance(data, dict):
        raise ConfigError("", "the config must be a mapping of keys to values")
    data = copy.deepcopy(data)
    cases_raw = data.pop("cases", None)
    compare = data.pop("compare", {})
    cfg_name = data.pop("name", name or "experiment")
    unknown = [k for k in data if k not in _CASE_KEYS]
    if unknown:
        close = difflib.get_close_matches(unknown[0], sorted(_CASE_KEYS | {"cases", "compare"}), 1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError(unknown[0], f"unknown key{hint}; valid: "
                          f"{', '.join(sorted(_CASE_KEYS | {'cases', 'compare'}))}")
    if cases_raw is None:
        cases_raw = {"default": {}}
    if not isinstance(cases_raw, dict) or not cases_raw:
        raise ConfigError("cases", "must be a non-empty mapping of case names to overrides")
    base_dir = Path(base_dir)
    try:
        base = CaseConfig.model_validate(_resolve_paths(dict(data, name=cfg_name), base_dir))
    except ValidationError as exc:
        raise ConfigError("", _format_error(_pick_error(exc.errors()), "")) from None
    cases: dict[str, CaseConfig] = {}
    resolved_cases: dict[str, dict] = {}
    for cname, over in cases_raw.items():
        if over is None:
            over = {}
        if not isinstance(over, dict):
            raise ConfigError(f"cases.{cname}", "must be a mapping of overrides")
        merged = _resolve_paths(_merge(data, over), base_dir)
        merged["name"] = str(cname)
        try:
            cases[str(cname)] = CaseConfig.model_validate(merged)
        except ValidationError as exc:
            raise ConfigError("", _format_error(_pick_error(exc.errors()),
                                                f"cases.{cname}")) from None
        resolved_cases[str(cname)] = over
    if not isinstance(compare, dict):
        raise ConfigError("compare", "must map case names to {metric: value}")
    raw = dict(base.model_dump(mode="json"), cases=resolved_cases, compare=compare)
    raw["name"] = cfg_name
    try:
        return ExperimentConfig(name=cfg_name, base=base, cases=cases, compare=compare,
                                source=source, raw=raw)
    except ValidationError as exc:
        raise ConfigError("", _format_error(_pick_error(exc.errors()), "")) from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (PyYAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key; SafeLoader reports it
                break
            if first is not None and key != "<<":
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key '{key}' (first given at line {first + 1})",
                    key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def load_config(path: str | os.PathLike) -> ExperimentConfig:
    """Read and validate a YAML config file.

    Raises:
        ConfigError: missing file, YAML syntax error (with its line), invalid values.
    """
    path = Path(path)
    if not path.is_file():
        what = "is a folder, not a config file" if path.is_dir() else "not found"
        raise ConfigError("", f"config file {what}: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("", f"cannot read config file {path}: {exc}") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError("", f"YAML syntax error in {path}{where}: {problem}") from None
    return parse_config(data, path.parent, source=path.resolve(), name=path.stem)


def dump_resolved(cfg: ExperimentConfig) -> str:
    """The resolved config as YAML (absolute paths), to repeat a run exactly."""
    return yaml.safe_dump(cfg.raw, sort_keys=False)
