"""YAML configuration: a config file validated into the schema, and dumped back.

A config describes one experiment: an arm, its estimate, a wall, a task, the
simulation settings, and named cases. Each case is a set of overrides merged
into the base before validation, so any value can differ between cases.
Relative paths are relative to the config file. The types are those of
:mod:`hybrid_impedance.schema`; this module only merges, resolves paths and
names the offending key.

The configs shipped with the package (the repository's ``configs/``, which a
wheel carries as ``hybrid_impedance/_data/configs/`` beside ``_data/urdf/``, so
that their ``../urdf/...`` paths hold in both places) can be named instead of
given as a path: :func:`resolve_config`.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import os
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from ..errors import ConfigError
from . import Case, Experiment
from .base import error_message, models_of, validating
from .yaml import dump_yaml, load_yaml

__all__ = ["choice_sections", "description", "dump_resolved", "ERD_PREFIX", "FRANKY_SIM_PREFIX",
           "load_config", "merge", "parse_config", "resolve_config", "shipped_configs",
           "shipped_dir", "shipped_list", "SWEEP_PREFIX", "validate_case"]


ERD_PREFIX = "example-robot-data://"
FRANKY_SIM_PREFIX = "franky-sim://"
_CASE_KEYS = set(Case.model_fields)
SWEEP_PREFIX = "sweep_"  # a shipped file named sweep_*.yaml is a sweep, the others configs


def shipped_dir() -> Path | None:
    """The folder of the shipped configs, or None if this installation has none.

    An installed wheel has it inside the package (``_data/configs``); a clone
    (or an editable install of one) has the repository's ``configs/``.
    """
    package = Path(__file__).resolve().parents[1]
    for folder, marker in ((package / "_data" / "configs", None),
                           (package.parent / "configs", package.parent / "pyproject.toml")):
        if folder.is_dir() and (marker is None or marker.is_file()):
            return folder
    return None


def shipped_configs(kind: str = "config") -> dict[str, Path]:
    """The shipped files of one kind, ``"config"`` or ``"sweep"``, by name (the file's stem)."""
    folder = shipped_dir()
    if folder is None:
        return {}
    files = sorted(folder.glob("*.yaml"))
    return {p.stem: p for p in files if p.stem.startswith(SWEEP_PREFIX) == (kind == "sweep")}


def description(path: Path) -> str:
    """A config's first comment line (the files begin with what they run), or ''."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#") and line.lstrip("#").strip():
            return line.lstrip("#").strip()
        if line.strip() and not line.startswith("#"):
            break
    return ""


def shipped_list(kind: str = "config") -> str:
    """The shipped files of a kind, one per line: the name and its description."""
    files = shipped_configs(kind)
    if not files:
        return f"no shipped {kind}s in this installation"
    width = max(map(len, files))
    lines = [f"{name:<{width}}  {description(p)}" for name, p in files.items()]
    return "\n".join(lines + [f"\n(files in {shipped_dir()})"])


def resolve_config(arg: str, kind: str = "config") -> Path:
    """The file a command line's CONFIG (or SWEEP) argument means.

    An existing file is taken as it is; otherwise a bare name (no folder, no
    suffix) is that of a shipped config (``paper``) or, for ``kind="sweep"``,
    of a shipped sweep (``sweep_uncertainty``). A folder named like a shipped
    config does not hide it.

    Raises:
        ConfigError: neither a file nor a shipped name; the message lists the names.
    """
    path = Path(os.path.expanduser(arg))
    if path.is_file():
        return path
    bare = "/" not in arg and os.sep not in arg and not path.suffix
    files = shipped_configs(kind)
    other = "sweep" if kind == "config" else "config"
    prog = {"config": "hic-run", "sweep": "hic-sweep"}
    if bare and arg in files:
        return files[arg]
    if bare and arg in shipped_configs(other):
        raise ConfigError(kind, f"'{arg}' is a shipped {other}; run it with {prog[other]} {arg}")
    if not bare and path.is_dir():
        return path  # load_yaml says it is a folder
    names = f"{', '.join(files) or 'none in this installation'} " \
            f"({prog[kind]} --list describes them)"
    if bare:
        raise ConfigError(kind, f"no file '{arg}' and no shipped {kind} of that name; "
                                f"shipped: {names}")
    raise ConfigError("", f"{kind} file not found: {arg}; shipped {kind}s go by name: {names}")


def merge(base: dict, over: dict, _path: str = "") -> dict:
    """``over`` merged into a copy of ``base``, mapping by mapping.

    A section that is a registry's choice (``compensator``, ``wall``, ``plant``,
    ``sensors``, ``sensors.acceleration``) is replaced, not merged into, when
    ``over`` names another entry than ``base`` by its tag: the keys of one
    entry are not options of another.
    """
    out = copy.deepcopy(base)
    for k, v in over.items():
        key = f"{_path}{k}"
        if isinstance(v, dict) and isinstance(out.get(k), dict) \
                and not _other_entry(key, out[k], v):
            out[k] = merge(out[k], v, key + ".")
        else:
            out[k] = copy.deepcopy(v)
    return out


def _other_entry(key: str, base: dict, over: dict) -> bool:
    """Whether ``over`` names another entry of the choice at ``key`` than ``base`` does."""
    reg = choice_sections().get(key)
    if reg is None or reg.tag not in over:
        return False
    return over[reg.tag] != base.get(reg.tag, reg.default)


def choice_sections() -> dict[str, Any]:
    """Dotted key of each section of a case that is a registry's choice → the registry."""
    if not _CHOICES:
        def walk(node: Any, prefix: str) -> None:
            metas: dict[str, Any]
            if isinstance(node, type) and issubclass(node, BaseModel):
                hints = {k: f.annotation for k, f in node.model_fields.items()}
                metas = {k: f.metadata for k, f in node.model_fields.items()}
            elif dataclasses.is_dataclass(node):
                hints = typing.get_type_hints(node, include_extras=True)
                metas = {k: getattr(h, "__metadata__", ()) for k, h in hints.items()}
            else:
                return
            for name, ann in hints.items():
                for meta in metas.get(name, ()):
                    reg = getattr(meta, "registry", None)
                    if reg is not None:
                        _CHOICES[prefix + name] = reg
                for sub in models_of(ann):
                    walk(sub, f"{prefix}{name}.")

        walk(Case, "")
    return _CHOICES


_CHOICES: dict[str, Any] = {}


def _resolve(p: Any, base_dir: Path, key: str = "robot.urdf") -> Any:
    if not isinstance(p, str):
        return p
    if p.startswith(FRANKY_SIM_PREFIX):  # franky-sim's FR3 URDF, where pip put it
        from ..plants.franka import resolve_urdf

        return str(resolve_urdf(p))
    if p.startswith(ERD_PREFIX):
        from ..errors import URDFError
        from ..robot.urdf import example_robot_data_path

        try:
            return str(example_robot_data_path(p[len(ERD_PREFIX):]))
        except URDFError as exc:  # the message names the key it came from
            exc.args = (f"{key}: {exc}",)
            raise
    if p == "example-robot-data":
        from ..robot.urdf import example_robot_data_dir

        return str(example_robot_data_dir())
    return str((base_dir / os.path.expanduser(p)).resolve()) if not os.path.isabs(p) else p


def _resolve_paths(case: dict, base_dir: Path) -> dict:
    robot = case.get("robot")
    if not isinstance(robot, dict):
        return case
    if "urdf" in robot:
        robot["urdf"] = _resolve(robot["urdf"], base_dir)
    if isinstance(robot.get("package_dirs"), list):
        robot["package_dirs"] = [_resolve(p, base_dir, "robot.package_dirs")
                                 for p in robot["package_dirs"]]
    comp = case.get("compensator")
    if isinstance(comp, dict) and isinstance(comp.get("init"), dict) \
            and isinstance(comp["init"].get("file"), str):
        comp["init"]["file"] = _resolve(comp["init"]["file"], base_dir, "compensator.init.file")
    return case


def validate_case(data: dict, prefix: str = "") -> Case:
    """A case mapping validated into a :class:`~hybrid_impedance.schema.Case`.

    Raises:
        ConfigError: one line naming the first offending key (under ``prefix``).
    """
    try:
        with validating():
            return Case.model_validate(data)
    except ValidationError as exc:
        raise ConfigError("", error_message(exc, prefix, Case)) from None


def _check_top(data: dict) -> None:
    valid = sorted(_CASE_KEYS | {"cases", "compare"})
    unknown = [k for k in data if k not in valid]
    if unknown:
        close = difflib.get_close_matches(unknown[0], valid, 1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError(unknown[0], f"unknown key{hint}; valid: {', '.join(valid)}")


def parse_config(data: Any, base_dir: str | os.PathLike = ".", source: Path | None = None,
                 name: str | None = None) -> Experiment:
    """Validate a config mapping (as loaded from YAML).

    Raises:
        ConfigError: one line naming the first offending key.
    """
    if not isinstance(data, dict):
        raise ConfigError("", "the config must be a mapping of keys to values")
    _check_top(data)
    data = copy.deepcopy(data)
    cases_raw = data.pop("cases", None)
    compare = data.pop("compare", {})
    cfg_name = data.pop("name", name or "experiment")
    if cases_raw is None:
        cases_raw = {"default": {}}
    if not isinstance(cases_raw, dict) or not cases_raw:
        raise ConfigError("cases", "must be a non-empty mapping of case names to overrides")
    base_dir = Path(base_dir)
    base = validate_case(_resolve_paths(dict(data, name=cfg_name), base_dir))
    cases: dict[str, Case] = {}
    overrides: dict[str, dict] = {}
    for cname, over in cases_raw.items():
        over = {} if over is None else over
        if not isinstance(over, dict):
            raise ConfigError(f"cases.{cname}", "must be a mapping of overrides")
        merged = _resolve_paths(merge(data, over), base_dir)
        merged["name"] = str(cname)
        cases[str(cname)] = validate_case(merged, f"cases.{cname}")
        overrides[str(cname)] = over
    if not isinstance(compare, dict):
        raise ConfigError("compare", "must map case names to {metric: value}")
    try:
        return Experiment(name=cfg_name, base=base, cases=cases, overrides=overrides,
                          compare=compare, source=source)
    except ConfigError as exc:
        raise ConfigError("compare", str(exc).split(": ", 1)[-1]) from None


def load_config(path: str | os.PathLike) -> Experiment:
    """Read and validate a YAML config file.

    Raises:
        ConfigError: missing file, YAML syntax error (with its line), invalid values.
    """
    path = Path(path)
    return parse_config(load_yaml(path), path.parent, source=path.resolve(), name=path.stem)


def dump_resolved(cfg: Experiment) -> str:
    """The resolved config as YAML (absolute paths), to repeat a run exactly."""
    return dump_yaml(cfg.raw)
