"""Dotted config keys, the assignments they make, the points, and a sweep file read in."""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pydantic.fields
from pydantic import ValidationError

from ...errors import ConfigError
from ...schema import Case
from ...schema.base import error_message, models_of
from ...schema.config import merge, parse_config
from ...schema.sweep import RESERVED_COLUMNS, ParameterSpec, SweepSpec, builtin_range
from ...schema.yaml import load_yaml

# ---------------------------------------------------------------------------
# Dotted keys against the config schema


def _is_list(annotation) -> bool:
    if typing.get_origin(annotation) is list:
        return True
    return any(_is_list(a) for a in typing.get_args(annotation))


def config_keys() -> dict[str, bool]:
    """Every dotted key of a case config, mapped to whether it holds a list."""
    out: dict[str, bool] = {}

    def walk(model: Any, prefix: str) -> None:
        # a core dataclass's annotations are strings (postponed): resolve them
        hints = {} if hasattr(model, "model_fields") else typing.get_type_hints(model)
        fields = getattr(model, "model_fields", None) or {
            f.name: pydantic.fields.FieldInfo(
                annotation=hints.get(f.name, f.type))
            for f in dataclasses.fields(model)}
        for fname, f in fields.items():
            if not prefix and fname == "name":
                continue  # the case name is not a value to sweep
            key = prefix + fname
            out[key] = _is_list(f.annotation)
            subs: list[Any] = models_of(f.annotation) or [
                a for a in typing.get_args(f.annotation) or (f.annotation,)
                if dataclasses.is_dataclass(a)]
            for sub in subs:
                walk(sub, key + ".")

    walk(Case, "")
    return out


def check_key(key: str, case_names: Sequence[str], where: str) -> None:
    """Raise ConfigError, naming the nearest valid key, unless key is a config key.

    A ``cases.<case>.`` prefix and integer list indices are allowed.
    """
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
                current = _get(merge(base, over), lparts)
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
    """Numpy scalars to Python numbers; linspace/logspace noise rounded off (12 digits)."""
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
    return list(builtin_range(*(p.range or ())))


def _mc_values(p: ParameterSpec, rng: np.random.Generator, n: int) -> list:
    v: np.ndarray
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
        choice = p.choice or []
        return [copy.deepcopy(choice[i]) for i in rng.integers(0, len(choice), size=n)]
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
        n = spec.samples or 0  # set for monte_carlo (SweepSpec checks it)
        cols = [_mc_values(p, np.random.default_rng(s), n) for p, s in zip(params, streams)]
        return [{p.column: col[i] for p, col in zip(params, cols)} for i in builtin_range(n)]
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
        raise ConfigError("", error_message(exc, "", SweepSpec)) from None
    config_path = (Path(base_dir) / os.path.expanduser(spec.config)).resolve()
    config_data = load_yaml(config_path, "base config")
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
    _check_keys(spec, all_cases)
    points = make_points(spec)
    sweep = Sweep(name=spec.name or name or "sweep", spec=spec, source=source,
                  config_path=config_path, config_data=config_data, cases=cases, points=points)
    _check_points(sweep)
    return sweep


def _check_keys(spec: SweepSpec, all_cases: list[str]) -> None:
    """Every dotted key exists and is set once; columns are unique; summary.x is one.

    Raises:
        ConfigError: naming the sweep file's key.
    """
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
        if p.column in RESERVED_COLUMNS:
            raise ConfigError(f"{where}.name", f"'{p.column}' is a column of the table; "
                              "choose another name")
        columns.add(p.column)
    if spec.summary.x is not None and spec.summary.x not in columns:
        close = difflib.get_close_matches(spec.summary.x, sorted(columns), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError("summary.x", f"no parameter '{spec.summary.x}'{hint}; "
                          f"parameters: {', '.join(sorted(columns))}")


def _check_points(sweep: Sweep) -> None:
    """Validate the config at every point; record the points it rejects in ``sweep.invalid``.

    Structural errors (an index out of range) are the sweep file's fault: raised.
    A value the config rejects at some points only fails those points.

    Raises:
        ConfigError: a structural error, or no point gives a valid config.
    """
    for i in builtin_range(len(sweep.points)):
        try:
            parse_config(sweep.point_config(i), sweep.config_path.parent, name=sweep.name)
        except ConfigError as exc:
            if exc.key.startswith(("parameters", "overrides")):
                raise
            sweep.invalid[i] = ("ConfigError", str(exc))
    if len(sweep.invalid) == len(sweep.points):
        first = sweep.invalid[0][1]
        raise ConfigError("", f"no point of the sweep gives a valid config; point 0: {first}")


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and validate a sweep file (YAML); relative paths are relative to it.

    Raises:
        ConfigError: missing file, YAML syntax error, invalid keys or values.
    """
    path = Path(path)
    data = load_yaml(path, "sweep file")
    return parse_sweep(data, path.parent, source=path.resolve(), name=path.stem)
