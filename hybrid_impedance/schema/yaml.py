"""Reading YAML files: one loader for every file the package reads (configs, sweeps).

A key given twice in one mapping is refused (PyYAML keeps the last one
silently), and every failure is one :class:`~hybrid_impedance.errors.ConfigError`
line naming the file and, for a syntax error, its line and column.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError

__all__ = ["dump_yaml", "load_yaml"]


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


def load_yaml(path: str | os.PathLike, what: str = "config file") -> Any:
    """The data of a YAML file.

    Raises:
        ConfigError: missing file, unreadable, YAML syntax error (with its line),
            duplicate key.
    """
    path = Path(path)
    if not path.is_file():
        state = "is a folder, not a config file" if path.is_dir() else "not found"
        raise ConfigError("", f"{what} {state}: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("", f"cannot read {what} {path}: {exc}") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError("", f"YAML syntax error in {path}{where}: {problem}") from None


def dump_yaml(data: Any) -> str:
    """YAML text of plain data, keys in the order given."""
    return yaml.safe_dump(data, sort_keys=False)
