"""Parameter sweeps: a grid or a seeded Monte Carlo over config values.

A sweep file names a base experiment config and the config values to vary,
by dotted key (``estimate.mass_scale``, ``wall.Ke1``, ``task.Kd.1``). Each
*point* of the sweep is one assignment of those values; at every point every
case of the base config runs. Points are independent tasks: a worker gets
plain data (the base config's mapping with the point's values written in),
parses and builds everything itself, and returns one row per case. They run
in local processes (:class:`concurrent.futures.ProcessPoolExecutor`) or on a
Dask cluster (``scheduler=ADDRESS``); the result is the same table.

Where a swept value goes: on top of each *merged* case (base plus the case's
own overrides), so the value at a point is the value every case runs with,
even where a case sets that key itself. A key written ``cases.<case>.<key>``
goes into that case only. The sweep's fixed ``overrides`` are written first,
then the point's values. See ``docs/sweeps.md``.

Like :mod:`~hybrid_impedance.config`, this module is part of the config layer:
it is the only place where a sweep file becomes objects.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
import os
import time
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .config import CaseConfig, _merge, _model_of, parse_config
from .errors import ConfigError

#: Table columns before the parameters, and after them before the metrics.
ID_COLUMNS = ("point", "case")
STATUS_COLUMNS = ("status", "error_type", "error")
TIME_COLUMNS = ("wall_s",)
#: Metric names of :func:`hybrid_impedance.metrics.compute_metrics` (a parameter
#: may not be named like a column).
METRIC_COLUMNS = ("sse_pos", "sse_vel", "sse_rot", "sse_fe", "max_abs_fe_error", "rms_fe_error",
                  "max_abs_pos_error", "eps_settle_time", "eps_final_rms", "samples",
                  "completed", "events", "torque_saturated_samples", "fe_tail_min",
                  "fe_osc_growth")
_RESERVED = set(ID_COLUMNS + STATUS_COLUMNS + TIME_COLUMNS + METRIC_COLUMNS)

Finite = Annotated[float, Field(allow_inf_nan=False)]
PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]

builtin_range = range  # ParameterSpec has a field named 'range'

_GRID_KINDS = ("values", "linspace", "logspace", "range")
_MC_KINDS = ("uniform", "loguniform", "normal", "integers", "choice")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ParameterSpec(_Strict):
    """One swept quantity: the config key(s) it sets and how its values are made.

    Exactly one of ``key``/``keys``, and exactly one generator: for a grid
    ``values``, ``linspace: [start, stop, num]``, ``logspace: [start, stop,
    num]`` (geometric) or ``range: [start, stop, step]`` (integers, stop
    excluded, as Python's); for a Monte Carlo ``uniform: [low, high]``,
    ``loguniform: [low, high]``, ``normal: [mean, std]``, ``integers: [low,
    high]`` (both included) or ``choice: [a, b, ...]``.
    """

    key: str | None = None
    keys: Annotated[list[str], Field(min_length=1)] | None = None
    name: str | None = None
    group: str | None = None
    values: Annotated[list[Any], Field(min_length=1)] | None = None
    linspace: tuple[Finite, Finite, Annotated[int, Field(ge=1)]] | None = None
    logspace: tuple[PosFloat, PosFloat, Annotated[int, Field(ge=1)]] | None = None
    range: Annotated[list[int], Field(min_length=1, max_length=3)] | None = None
    uniform: tuple[Finite, Finite] | None = None
    loguniform: tuple[PosFloat, PosFloat] | None = None
    normal: tuple[Finite, NonNegFloat] | None = None
    integers: tuple[int, int] | None = None
    choice: Annotated[list[Any], Field(min_length=1)] | None = None

    @model_validator(mode="after")
    def _one_of(self) -> ParameterSpec:
        if (self.key is None) == (self.keys is None):
            raise ValueError("give exactly one of 'key' or 'keys'")
        kinds = [k for k in _GRID_KINDS + _MC_KINDS if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError(f"give exactly one generator of {', '.join(_GRID_KINDS)} (grid) "
                             f"or {', '.join(_MC_KINDS)} (monte_carlo); got "
                             f"{', '.join(kinds) or 'none'}")
        for name in ("uniform", "loguniform", "integers"):
            lo_hi = getattr(self, name)
            if lo_hi is not None and lo_hi[0] > lo_hi[1]:
                raise ValueError(f"{name}: low {lo_hi[0]} is above high {lo_hi[1]}")
        if self.range is not None:
            if len(self.range) == 3 and self.range[2] == 0:
                raise ValueError("range: step must not be 0")
            if not list(builtin_range(*self.range)):
                raise ValueError(f"range {self.range} is empty")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in _GRID_KINDS + _MC_KINDS if getattr(self, k) is not None)

    @property
    def all_keys(self) -> list[str]:
        return [self.key] if self.key is not None else list(self.keys or [])

    @property
    def column(self) -> str:
        return self.name or self.all_keys[0]


class SummarySpec(_Strict):
    """The summary figure: metrics against one parameter, a line per case."""

    x: str | None = None
    metrics: Annotated[list[str], Field(min_length=1)] = ["sse_pos", "sse_vel", "sse_fe"]
    log_y: bool = True


class SweepSpec(_Strict):
    """A sweep file (YAML), validated."""

    name: str | None = None
    config: str
    cases: Annotated[list[str], Field(min_length=1)] | None = None
    method: Literal["grid", "monte_carlo"] = "grid"
    samples: Annotated[int, Field(ge=1)] | None = None
    seed: int = 0
    overrides: dict[str, Any] = {}
    parameters: Annotated[list[ParameterSpec], Field(min_length=1)]
    summary: SummarySpec = SummarySpec()

    @model_validator(mode="after")
    def _method(self) -> SweepSpec:
        allowed = _GRID_KINDS if self.method == "grid" else _MC_KINDS
        for i, p in enumerate(self.parameters):
            if p.kind not in allowed:
                raise ValueError(f"parameters.{i}: '{p.kind}' is not a {self.method} generator; "
                                 f"use one of {', '.join(allowed)}")
            if p.group is not None and self.method != "grid":
                raise ValueError(f"parameters.{i}.group: groups apply to grids only")
        if self.method == "monte_carlo" and self.samples is None:
            raise ValueError("samples: a monte_carlo sweep needs 'samples: N'")
        if self.method == "grid" and self.samples is not None:
            raise ValueError("samples: only a monte_carlo sweep takes 'samples'")
        return self


# ---------------------------------------------------------------------------
# Dotted keys against the config schema


def _is_list(annotation) -> bool:
    if typing.get_origin(annotation) is list:
        return True
    return any(_is_list(a) for a in typing.get_args(annotation))


def config_keys() -> dict[str, bool]:
    """Every dotted key of a case config, mapped to whether it holds a list."""
    out: dict[str, bool] = {}

    def walk(model, prefix: str):
        for fname, f in model.model_fields.items():
            if not prefix and fname == "name":
                continue  # the case name is not a value to sweep
            key = prefix + fname
            out[key] = _is_list(f.annotation)
            sub = _model_of(f.annotation)
            if sub is not None:
                walk(sub, key + ".")

    walk(CaseConfig, "")
    return out


def check_key(key: str, case_names: Sequence[str], where: str) -> None:
    """Raise ConfigError unless key is a config key (``cases.<case>.`` prefix and
    integer list indices allowed), naming the nearest valid one."""
    parts = key.split(".")
    if parts[0] == "cases":
        if len(parts) < 3:
            raise ConfigError(where, f"'{key}': write cases.<case>.<key>")
        if parts[1] not in case_names:
            close = difflib.get_close_matches(parts[1], list(case_names), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError(where, f"'{key}': no case '{parts[1]}'{hint}; "
                              f"cases: {', '.join(case_names)}")
        parts = parts[2:]
    keys = config_keys()
    path: list[str] = []
    for i, p in enumerate(parts):
        if p.lstrip("-").isdigit():
            parent = ".".join(path)
            if not path or not keys.get(parent, False):
                raise ConfigError(where, f"'{key}': '{parent or p}' is not a list; "
                                  "an index can only follow a list-valued key")
            if i != len(parts) - 1:
                raise ConfigError(where, f"'{key}': nothing can follow a list index")
            if int(p) < 0:
                raise ConfigError(where, f"'{key}': list index must be ≥ 0")
            return
        path.append(p)
        dotted = ".".join(path)
        if dotted not in keys:
            close = difflib.get_close_matches(dotted, list(keys), n=1, cutoff=0.6)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError(where, f"unknown config key '{key}'{hint}")


def _get(d: dict, parts: Sequence[str]):
    node: Any = d
    for p in parts:
        if not isinstance(node, dict) or p not in node:
            return None
        node = node[p]
    return node


def _put(d: dict, parts: Sequence[str], value) -> None:
    node = d
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            node[p] = {}
        node = node[p]
    node[parts[-1]] = copy.deepcopy(value)


def apply_assignments(config: dict, assignments: Sequence[tuple[str, Any]],
                      where: Sequence[str] | None = None) -> dict:
    """A copy of a config mapping with dotted-key values written into its cases.

    A key ``a.b`` goes into every case's overrides, so that the merged case
    has that value (whatever the case itself says); ``cases.<case>.a.b`` goes
    into that case only; a last integer component (``task.Kd.1``) replaces
    one element of the merged case's list. Later assignments win.

    Args:
        config: a config mapping as loaded from YAML (not modified).
        assignments: (dotted key, value) pairs, applied in order.
        where: for each assignment, the sweep-file key to name in errors.

    Raises:
        ConfigError: a list index out of range, or a list key holding a scalar.
    """
    out = copy.deepcopy(config)
    cases = out.get("cases")
    if cases is None:
        cases = out["cases"] = {"default": {}}
    base = {k: v for k, v in out.items() if k not in ("cases", "compare", "name")}
    for j, (key, value) in enumerate(assignments):
        parts = key.split(".")
        targets = list(cases)
        if parts[0] == "cases":
            targets, parts = [parts[1]], parts[2:]
        for cname in targets:
            if cases.get(cname) is None:
                cases[cname] = {}
            over = cases[cname]
            if parts[-1].isdigit():
                idx, lparts = int(parts[-1]), parts[:-1]
                current = _get(_merge(base, over), lparts)
                label = where[j] if where else key
                if not isinstance(current, list):
                    raise ConfigError(label, f"'{key}': case '{cname}' has "
                                      f"{'.'.join(lparts)} = {current!r}, not a list")
                if idx >= len(current):
                    raise ConfigError(label, f"'{key}': index {idx} is out of range for "
                                      f"{'.'.join(lparts)} = {current!r} in case '{cname}'")
                current = list(current)
                current[idx] = copy.deepcopy(value)
                _put(over, lparts, current)
            else:
                _put(over, parts, value)
    return out


# ---------------------------------------------------------------------------
# Points


def _plain(v):
    """numpy scalars to Python numbers; linspace/logspace noise rounded off (12 digits)."""
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating | float):
        return float(f"{float(v):.12g}")
    return v


def _grid_values(p: ParameterSpec) -> list:
    if p.values is not None:
        return list(p.values)
    if p.linspace is not None:
        a, b, n = p.linspace
        return [_plain(v) for v in np.linspace(a, b, n)]
    if p.logspace is not None:
        a, b, n = p.logspace
        return [_plain(v) for v in np.geomspace(a, b, n)]
    return list(builtin_range(*p.range))


def _mc_values(p: ParameterSpec, rng: np.random.Generator, n: int) -> list:
    if p.uniform is not None:
        v = rng.uniform(*p.uniform, size=n)
    elif p.loguniform is not None:
        lo, hi = p.loguniform
        v = np.exp(rng.uniform(math.log(lo), math.log(hi), size=n))
    elif p.normal is not None:
        v = rng.normal(*p.normal, size=n)
    elif p.integers is not None:
        v = rng.integers(p.integers[0], p.integers[1], size=n, endpoint=True)
    else:
        return [copy.deepcopy(p.choice[i]) for i in rng.integers(0, len(p.choice), size=n)]
    # Monte Carlo draws keep full precision (no rounding).
    return [int(x) if isinstance(x, np.integer) else float(x) for x in v]


def make_points(spec: SweepSpec) -> list[dict[str, Any]]:
    """The sweep's points, each {parameter column: value}, in a fixed order.

    Grid: the Cartesian product over groups (a parameter without ``group`` is
    its own group; a group's parameters vary together and need equally many
    values), the first group varying slowest. Monte Carlo: ``samples`` draws;
    parameter i draws from its own stream, spawned from ``seed``
    (:class:`numpy.random.SeedSequence`), so adding a parameter at the end
    does not change the others' values.
    """
    params = spec.parameters
    if spec.method == "monte_carlo":
        streams = np.random.SeedSequence(spec.seed).spawn(len(params))
        cols = [_mc_values(p, np.random.default_rng(s), spec.samples) for p, s in
                zip(params, streams)]
        return [{p.column: col[i] for p, col in zip(params, cols)}
                for i in builtin_range(spec.samples)]
    groups: dict[str, list[tuple[ParameterSpec, list]]] = {}
    for i, p in enumerate(params):
        groups.setdefault(p.group if p.group is not None else f"\0{i}", []).append(
            (p, _grid_values(p)))
    for gname, members in groups.items():
        sizes = {len(v) for _, v in members}
        if len(sizes) > 1:
            raise ConfigError("parameters", f"group '{gname}' mixes parameters with "
                              f"{' and '.join(str(len(v)) for _, v in members)} values; "
                              "a group's parameters vary together and need equally many")
    axes = [[{p.column: v[k] for p, v in members} for k in builtin_range(len(members[0][1]))]
            for members in groups.values()]
    points = []
    for combo in itertools.product(*axes):
        pt: dict[str, Any] = {}
        for part in combo:
            pt.update(part)
        points.append(pt)
    return points


# ---------------------------------------------------------------------------
# The sweep


@dataclass
class Sweep:
    """A validated sweep: the base config, its points and what each point sets.

    Attributes:
        name: run folder name.
        spec: the validated sweep file.
        source: the sweep file (None when built from a mapping).
        config_path: the base config file.
        config_data: the base config mapping as loaded from YAML.
        cases: the cases that run at every point, in config order.
        points: {parameter column: value} per point.
        invalid: point index -> (error type, message) for points whose config
            does not validate; they are recorded as failed without running.
    """

    name: str
    spec: SweepSpec
    source: Path | None
    config_path: Path
    config_data: dict
    cases: list[str]
    points: list[dict[str, Any]]
    invalid: dict[int, tuple[str, str]] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        """The parameter columns of the table, in sweep-file order."""
        return [p.column for p in self.spec.parameters]

    def assignments(self, i: int) -> list[tuple[str, Any]]:
        """(dotted key, value) pairs of point i: the fixed overrides, then the parameters."""
        pairs = list(self.spec.overrides.items())
        for p in self.spec.parameters:
            pairs += [(k, self.points[i][p.column]) for k in p.all_keys]
        return pairs

    def point_config(self, i: int) -> dict:
        """The base config mapping with point i's values written into its cases."""
        where = [f"overrides.{k}" for k in self.spec.overrides]
        for j, p in enumerate(self.spec.parameters):
            where += [f"parameters.{j}"] * len(p.all_keys)
        return apply_assignments(self.config_data, self.assignments(i), where)

    def payload(self, i: int) -> dict:
        """Plain data (JSON-serializable) that a worker needs to run point i."""
        return {"point": i, "name": self.name, "config": self.point_config(i),
                "base_dir": str(self.config_path.parent), "cases": list(self.cases),
                "values": dict(self.points[i])}

    def hash(self) -> str:
        """SHA-256 of the sweep file's content and the base config's."""
        blob = json.dumps({"spec": self.spec.model_dump(mode="json"),
                           "config": self.config_data}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()


def _format_error(err: dict) -> str:
    loc = [str(p) for p in err["loc"]]
    key = ".".join(loc)
    if err["type"] == "extra_forbidden":
        node: Any = SweepSpec
        for part in loc[:-1]:
            if part.isdigit():
                continue
            f = getattr(node, "model_fields", {}).get(part)
            node = _model_of(f.annotation) if f is not None else None
            if node is None:
                break
        valid = list(getattr(node, "model_fields", {})) if node is not None else []
        close = difflib.get_close_matches(loc[-1], valid, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        return f"{key}: unknown key{hint}" + (f"; valid: {', '.join(valid)}" if valid else "")
    if err["type"] == "missing":
        return f"{key}: required key is missing"
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "value_error":
        return f"{key}: {msg}" if key else msg
    got = err.get("input")
    shown = "a mapping" if isinstance(got, dict) else repr(got)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return f"{key}: {msg} (got {shown})"


def _read_yaml(path: Path, what: str):
    if not path.is_file():
        raise ConfigError("", f"{what} not found: {path}")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError("", f"YAML syntax error in {path}{at}: {problem}") from None


def parse_sweep(data: Any, base_dir: str | os.PathLike = ".", source: Path | None = None,
                name: str | None = None) -> Sweep:
    """Validate a sweep mapping and its base config; make the points.

    Raises:
        ConfigError: one line naming the first offending key (the base
            config's own errors are prefixed with ``config:`` and its path).
    """
    if not isinstance(data, dict):
        raise ConfigError("", "the sweep file must be a mapping of keys to values")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError("", _format_error(exc.errors()[0])) from None
    config_path = (Path(base_dir) / os.path.expanduser(spec.config)).resolve()
    config_data = _read_yaml(config_path, "base config")
    try:
        base = parse_config(config_data, config_path.parent, source=config_path,
                            name=config_path.stem)
    except ConfigError as exc:
        raise ConfigError("config", f"{config_path}: {exc}") from None
    all_cases = list(base.cases)
    cases = all_cases if spec.cases is None else spec.cases
    for c in cases:
        if c not in all_cases:
            close = difflib.get_close_matches(c, all_cases, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError("cases", f"no case '{c}' in {config_path.name}{hint}; "
                              f"cases: {', '.join(all_cases)}")
    seen: dict[str, str] = {}
    for k in spec.overrides:
        check_key(k, all_cases, f"overrides.{k}")
        seen[k] = f"overrides.{k}"
    columns: set[str] = set()
    for i, p in enumerate(spec.parameters):
        where = f"parameters.{i}"
        for k in p.all_keys:
            check_key(k, all_cases, f"{where}.key" if p.key else f"{where}.keys")
            if k in seen:
                raise ConfigError(where, f"'{k}' is already set by {seen[k]}")
            seen[k] = where
        if p.column in columns:
            raise ConfigError(f"{where}.name", f"two parameters are named '{p.column}'")
        if p.column in _RESERVED:
            raise ConfigError(f"{where}.name", f"'{p.column}' is a column of the table; "
                              "choose another name")
        columns.add(p.column)
    if spec.summary.x is not None and spec.summary.x not in columns:
        close = difflib.get_close_matches(spec.summary.x, sorted(columns), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError("summary.x", f"no parameter '{spec.summary.x}'{hint}; "
                          f"parameters: {', '.join(sorted(columns))}")
    points = make_points(spec)
    sweep = Sweep(name=spec.name or name or "sweep", spec=spec, source=source,
                  config_path=config_path, config_data=config_data, cases=cases, points=points)
    # Structural errors (an index out of range) are the sweep file's fault: raise.
    # A value the config rejects at some points only fails those points.
    for i in builtin_range(len(points)):
        try:
            parse_config(sweep.point_config(i), config_path.parent, name=sweep.name)
        except ConfigError as exc:
            if exc.key.startswith(("parameters", "overrides")):
                raise
            sweep.invalid[i] = ("ConfigError", str(exc))
    if len(sweep.invalid) == len(points):
        first = sweep.invalid[0][1]
        raise ConfigError("", f"no point of the sweep gives a valid config; point 0: {first}")
    return sweep


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and validate a sweep file (YAML); relative paths are relative to it.

    Raises:
        ConfigError: missing file, YAML syntax error, invalid keys or values.
    """
    path = Path(path)
    data = _read_yaml(path, "sweep file")
    return parse_sweep(data, path.parent, source=path.resolve(), name=path.stem)


# ---------------------------------------------------------------------------
# Running a point (in a worker process)


def _error_fields(exc: BaseException) -> dict:
    # One line for the table: a multi-line message (Dask's, for one) is joined, not cut.
    msg = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    if len(msg) > 500:
        msg = msg[:497] + "..."
    return {"status": "error", "error_type": type(exc).__name__,
            "error": msg or type(exc).__name__}


def failed_rows(payload: dict, exc: BaseException, wall_s: float | None = None) -> list[dict]:
    """One error row per case of a point that could not run at all."""
    return [{"point": payload["point"], "case": c, **_error_fields(exc), "wall_s": wall_s}
            for c in payload["cases"]]


def run_point(payload: dict) -> list[dict]:
    """Run every case of one sweep point; one row per case (plain data).

    Runs in a worker: parses the config itself and builds every object
    afresh, so points share no state. A case that raises is recorded with
    the error's type and message, and the other cases still run; a case
    whose simulation stopped on a fault keeps the metrics of the samples it
    has, with status ``fault``.
    """
    from .experiment import run_case
    from .model import load_urdf

    t0 = time.perf_counter()
    try:
        cfg = parse_config(payload["config"], payload["base_dir"], name=payload["name"])
    except Exception as exc:
        return failed_rows(payload, exc, time.perf_counter() - t0)
    cache: dict = {}  # the uncompensated run doubles as the NN's off-line training data
    robots: dict = {}
    rows = []
    for name in payload["cases"]:
        t = time.perf_counter()
        row: dict[str, Any] = {"point": payload["point"], "case": name}
        try:
            cc = cfg.cases[name]
            rc = cc.robot
            key = json.dumps(rc.model_dump(mode="json", exclude={"friction"}), sort_keys=True)
            if key not in robots:
                robots[key] = load_urdf(rc.urdf, rc.tool_frame, package_dirs=rc.package_dirs,
                                        locked_joints=rc.locked_joints, q_lock=rc.q_lock)
            run = run_case(cc, cache=cache, robot=robots[key])
        except Exception as exc:
            row.update(_error_fields(exc))
        else:
            fault = run.result.fault
            if fault is None:
                row.update(status="ok", error_type=None, error=None)
            else:
                row.update(status="fault", error_type=type(fault).__name__, error=str(fault))
            row.update(run.metrics)
        row["wall_s"] = time.perf_counter() - t
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------
# Executing a sweep

Done = Callable[[int, list[dict]], None]


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _run_local(payloads: list[dict], workers: int, done: Done) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: fresh interpreters that inherit no threads, locks or state of this one.
    ex = ProcessPoolExecutor(max_workers=max(1, min(workers, len(payloads))),
                             mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = {ex.submit(run_point, p): p for p in payloads}
        for fut in as_completed(futures):
            p = futures[fut]
            try:
                rows = fut.result()
            except Exception as exc:  # the worker died (BrokenProcessPool) or did not unpickle
                rows = failed_rows(p, exc)
            done(p["point"], rows)
    except BaseException:
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def connect(address: str):
    """A ``distributed.Client`` connected to the Dask scheduler at address.

    Raises:
        ConfigError: dask.distributed is not installed, or no scheduler answers
            within 10 s.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--scheduler", "needs dask.distributed: "
                          "pip install 'hybrid-impedance[dask]'") from None
    try:
        return Client(address, timeout=10, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError("--scheduler", f"cannot connect to a Dask scheduler at "
                          f"{address}: {msg}") from None


def _run_dask(payloads: list[dict], client, done: Done) -> None:
    from distributed import as_completed

    token = hashlib.sha1(f"{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:10]
    futures: dict = {}
    try:
        for p in payloads:
            fut = client.submit(run_point, p, key=f"hic-sweep-{token}-{p['point']}", pure=False)
            futures[fut.key] = (fut, p)
        for fut in as_completed([f for f, _ in futures.values()], loop=client.loop):
            p = futures[fut.key][1]
            try:
                rows = fut.result()
            except Exception as exc:  # e.g. KilledWorker, or the package missing on a worker
                rows = failed_rows(p, exc)
            done(p["point"], rows)
            fut.release()
    except BaseException:
        for fut, _ in futures.values():
            fut.cancel()
        raise


def run_sweep(sweep: Sweep, *, workers: int | None = None, scheduler=None,
              progress: bool = True, on_point: Done | None = None) -> list[dict]:
    """Run every point of a sweep; rows sorted by point, then case (config order).

    Args:
        workers: local processes (default: every core this process may use).
            Ignored with ``scheduler``.
        scheduler: address of a Dask scheduler (``tcp://host:8786``) or a
            connected ``distributed.Client`` (see :func:`connect`): the points
            run there as independent tasks. The scheduler (it unpickles the
            tasks) and the workers need this package, and the workers the
            base config's files (URDF) at the same paths.
        progress: show a progress bar with a time estimate (tqdm, on stderr).
        on_point: called in this process with (point, rows) as each point
            completes (e.g. to append to a log).

    Returns:
        One row per point and case: ``point``, ``case``, the parameter
        columns, ``status`` (``ok``, ``fault`` or ``error``), ``error_type``,
        ``error``, the metrics, ``wall_s``.
    """
    from tqdm.auto import tqdm

    results: dict[int, list[dict]] = {}
    failed = 0
    bar = tqdm(total=len(sweep.points), unit="point", desc=sweep.name, disable=not progress,
               dynamic_ncols=True, smoothing=0.1)

    def done(i: int, rows: list[dict]) -> None:
        nonlocal failed
        values = sweep.points[i]
        rows = [{"point": r["point"], "case": r["case"], **values,
                 **{k: v for k, v in r.items() if k not in ("point", "case")}} for r in rows]
        results[i] = rows
        failed += any(r["status"] != "ok" for r in rows)
        bar.update(1)
        if failed:
            bar.set_postfix(failed=failed, refresh=False)
        if on_point is not None:
            on_point(i, rows)

    try:
        for i, (etype, msg) in sorted(sweep.invalid.items()):
            done(i, [{"point": i, "case": c, "status": "error", "error_type": etype,
                      "error": msg, "wall_s": None} for c in sweep.cases])
        payloads = [sweep.payload(i) for i in builtin_range(len(sweep.points))
                    if i not in sweep.invalid]
        if payloads:
            if isinstance(scheduler, str):
                client = connect(scheduler)
                try:
                    _run_dask(payloads, client, done)
                finally:
                    client.close()
            elif scheduler is not None:
                _run_dask(payloads, scheduler, done)
            else:
                _run_local(payloads, workers or default_workers(), done)
    finally:
        bar.close()
    return [r for i in sorted(results) for r in results[i]]


def table_columns(sweep: Sweep, rows: Sequence[dict]) -> list[str]:
    """Column order: point, case, parameters, status, error, metrics, wall_s."""
    cols = list(ID_COLUMNS) + sweep.columns + list(STATUS_COLUMNS)
    known = set(cols) | set(TIME_COLUMNS)
    metrics = [m for m in METRIC_COLUMNS if any(m in r for r in rows)]
    extra = [k for r in rows for k in r if k not in known and k not in METRIC_COLUMNS]
    return cols + metrics + list(dict.fromkeys(extra)) + list(TIME_COLUMNS)


def _cell(v):
    """A table cell: scalars as they are, anything else (lists) as JSON text."""
    if v is None or isinstance(v, bool | int | float | str):
        return v
    return json.dumps(v)


def table(sweep: Sweep, rows: Sequence[dict]) -> tuple[list[str], list[list]]:
    """(columns, rows as lists). A parameter column whose values are not all
    numbers (or all strings) holds JSON text in every row."""
    cols = table_columns(sweep, rows)
    data = [[_cell(r.get(c)) for c in cols] for r in rows]
    for j, c in enumerate(cols):
        if c not in sweep.columns:
            continue
        vals = [r.get(c) for r in rows]
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)
        strings = all(isinstance(v, str) for v in vals)
        if not (numeric or strings):
            for row, v in zip(data, vals):
                row[j] = json.dumps(v)
    return cols, data


def write_csv(path: str | os.PathLike, cols: list[str], data: list[list]) -> None:
    """The table as CSV (floats written with full precision, None as empty)."""
    import csv
    import io

    from .results import atomic_write

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in data:
        w.writerow(["" if v is None else repr(v) if isinstance(v, float) else v for v in row])
    atomic_write(path, buf.getvalue())


def write_parquet(path: str | os.PathLike, cols: list[str], data: list[list]) -> bool:
    """The table as Parquet if pyarrow is installed; returns whether it was written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    import io

    from .results import atomic_write

    arrays = {}
    for j, c in enumerate(cols):
        vals = [row[j] for row in data]
        if all(v is None or (isinstance(v, int | float) and not isinstance(v, bool))
               for v in vals) and any(isinstance(v, float) for v in vals):
            vals = [None if v is None else float(v) for v in vals]  # one type per column
        try:
            arrays[c] = pa.array(vals)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays[c] = pa.array([None if v is None else str(v) for v in vals])
    buf = io.BytesIO()
    pq.write_table(pa.table(arrays), buf)
    atomic_write(path, buf.getvalue())
    return True


def failure_summary(rows: Sequence[dict]) -> list[str]:
    """One line per distinct (status, error type, message) among failed rows."""
    counts: dict[tuple, list] = {}
    for r in rows:
        if r["status"] != "ok":
            counts.setdefault((r["status"], r["error_type"], r["error"]), []).append(
                (r["point"], r["case"]))
    lines = []
    for (status, etype, msg), where in counts.items():
        shown = ", ".join(f"{p}/{c}" for p, c in where[:4]) + (" ..." if len(where) > 4 else "")
        lines.append(f"{len(where)} × {status} ({shown}): {etype}: {msg}")
    return lines


def point_table(sweep: Sweep) -> str:
    """The points as aligned text (for ``--dry-run``)."""
    cols = ["point"] + sweep.columns
    rows = [[str(i)] + [json.dumps(p[c]) if not isinstance(p[c], str) else p[c]
                        for c in sweep.columns] for i, p in enumerate(sweep.points)]
    for i, (_, msg) in sweep.invalid.items():
        rows[i].append(f"invalid: {msg}")
    widths = [max(len(c), *(len(r[j]) for r in rows)) for j, c in enumerate(cols)]
    out = ["  ".join(c.rjust(w) for c, w in zip(cols, widths))]
    out += ["  ".join([v.rjust(w) for v, w in zip(r, widths)] + r[len(cols):]) for r in rows]
    return "\n".join(out)
