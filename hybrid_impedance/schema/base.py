"""The base of the experiment schema: validated value types and one-line errors.

Every section of an experiment (a pose, a reference, the task, the
simulation settings, ...) is a frozen pydantic model derived from
:class:`Spec`. The same types are built from Python (``hi.Pose([0.5, 0,
0.3])``, positional arguments allowed) and validated from a YAML mapping
(:meth:`pydantic.BaseModel.model_validate`); a run is saved by dumping them.
A rule is written once, in the type that owns the value.

:func:`error_message` turns a :class:`pydantic.ValidationError` into the one
line a user sees, naming the offending key (``task.Kd[1]: negative
stiffness ...``); the API raises it as a :class:`~hybrid_impedance.errors.ConfigError`
at construction, the config layer with the key path from the file's root.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import difflib
import math
import typing
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from ..errors import ConfigError
from ..registry import SectionError

__all__ = ["error_message", "error_parts", "Finite", "Int", "key_path", "KeyedValueError", "Live",
           "models_of", "NonNegFloat", "Num", "omit_defaults", "per_axis", "PosFloat", "Seed",
           "Spec", "validating", "Vec3"]


def _no_bool(v: Any) -> Any:
    # YAML's yes/no/true/false would otherwise pass as 1.0/0.0 without a word,
    # and .nan would be reported as "not greater than 0".
    if isinstance(v, bool):
        raise ValueError(f"expected a number, got the boolean {v}")
    if isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v}")
    return v


Num = Annotated[float, BeforeValidator(_no_bool)]
Finite = Annotated[Num, Field(allow_inf_nan=False)]
PosFloat = Annotated[Num, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[Num, Field(ge=0, allow_inf_nan=False)]
Int = Annotated[int, BeforeValidator(_no_bool)]
Seed = Annotated[Int, Field(ge=0)]  # numpy's generators take non-negative seeds
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]


def omit_defaults(dumped: Any, obj: BaseModel, *fields: str) -> Any:
    """A wrap serializer's output without those ``fields`` where ``obj`` has their default.

    For sections added after configs were saved (``sensors``,
    ``compensator.learning``): left out at their default, so a resolved
    config, and its SHA-256, stay byte for byte what they were.
    """
    if isinstance(dumped, dict):
        for name in fields:
            if getattr(obj, name) == type(obj).model_fields[name].default:
                dumped.pop(name, None)
    return dumped


# How deep in Spec constructors we are (pydantic calls a custom __init__ for
# every nested section); only the outermost one turns errors into a ConfigError.
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("spec_depth", default=0)


class KeyedValueError(ValueError):
    """A validator's error about a sub-key (``Kd[1]``) of the model being validated."""

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(message)


class Spec(BaseModel):
    """A frozen, validated section of an experiment.

    Positional arguments fill the fields in :attr:`_positional` order (the
    field order unless a class says otherwise). Invalid values raise a
    :class:`~hybrid_impedance.errors.ConfigError` naming the key under
    :attr:`_key` (``pose.position: ...``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)
    _key: ClassVar[str] = ""
    _positional: ClassVar[tuple[str, ...] | None] = None

    def __init__(self, *args: Any, **data: Any):
        names = self._positional or tuple(type(self).model_fields)
        if len(args) > len(names):
            raise TypeError(f"{type(self).__name__} takes at most {len(names)} positional "
                            f"arguments ({len(args)} given)")
        data.update(zip(names, args))
        token = _DEPTH.set(_DEPTH.get() + 1)
        try:
            super().__init__(**data)
        except ValidationError as exc:
            if _DEPTH.get() > 1:  # a section of a mapping being validated: the caller names it
                raise
            raise ConfigError("", error_message(exc, self._key, type(self))) from None
        finally:
            _DEPTH.reset(token)


@contextlib.contextmanager
def validating():
    """Within it, invalid sections raise :class:`pydantic.ValidationError`.

    Not a ConfigError: the caller names the key from its own root.
    """
    token = _DEPTH.set(_DEPTH.get() + 1)
    try:
        yield
    finally:
        _DEPTH.reset(token)


def _clean_loc(loc: tuple) -> list:
    """A pydantic error location without the tags of union members (``float``, ``list[...]``).

    The schema's unions are of plain types only: a section that is a choice or
    may hold a live object validates through one function
    (:mod:`hybrid_impedance.registry`, :func:`live`), which puts no tag in the location.
    """
    out: list = []
    for p in loc:
        if isinstance(p, int):
            out.append(p)
        elif not (p.startswith(("function-", "union[")) or p in ("float", "int", "str", "bool")
                  or "[" in p):
            out.append(p)
    return out


@dataclasses.dataclass(frozen=True)
class Live:
    """``Annotated`` metadata: a section that is ``spec`` or a live object of ``types``.

    A live object (a loaded estimate model, a reference with ``sample()``) is
    taken as it is and has no YAML form; anything else is validated as
    ``spec``, its errors at their own keys.
    """

    spec: type
    types: tuple[type, ...]

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> Any:
        from pydantic_core import core_schema

        def validate(v: Any, inner: Any) -> Any:
            return v if isinstance(v, self.types) and not isinstance(v, dict) else inner(v)

        return core_schema.no_info_wrap_validator_function(
            validate, handler.generate_schema(self.spec),
            serialization=core_schema.simple_ser_schema("any"))  # by the value's own type

    def spec_types(self) -> tuple[type, ...]:
        """The section's type (for the sweep's dotted keys)."""
        return (self.spec,)


def key_path(parts: list) -> str:
    """``["task", "Kd", 1]`` → ``task.Kd[1]``."""
    key = ""
    for p in parts:
        key += f"[{p}]" if isinstance(p, int) else (f".{p}" if key else str(p))
    return key


def _pick(errors: Sequence[Any]) -> Any:
    """The most specific error about the first offending key.

    A value like ``mass_scale: [1, -1]`` fails both members of ``float | list``;
    the list member's error (``mass_scale[1]``) says what is wrong, the float
    member's ("not a number") does not.
    """
    first = _clean_loc(errors[0]["loc"])
    same = [e for e in errors if _clean_loc(e["loc"])[:len(first)] == first]
    return max(same, key=lambda e: len(_clean_loc(e["loc"])))


def models_of(annotation: Any) -> list[type]:
    """The sections (pydantic models, or the core's dataclasses) an annotation admits.

    A choice (``Annotated[..., REGISTRY.choice()]``) admits every registered spec type.
    """
    if isinstance(annotation, type) and (issubclass(annotation, BaseModel)
                                         or dataclasses.is_dataclass(annotation)):
        return [annotation] if annotation is not Spec else []
    out: list[type] = []
    for meta in getattr(annotation, "__metadata__", ()):
        if hasattr(meta, "spec_types"):
            out += [m for m in meta.spec_types() if m not in out]
    return out + [m for arg in typing.get_args(annotation) for m in models_of(arg)
                  if m not in out]


def _fields(node: type) -> dict[str, Any]:
    """Key → annotation of a section's fields (a model's, or a dataclass's init fields)."""
    if issubclass(node, BaseModel):
        return {k: f.annotation for k, f in node.model_fields.items() if not f.exclude}
    try:
        hints = typing.get_type_hints(node)
    except (NameError, TypeError):  # an annotation that does not resolve: names only
        hints = {}
    return {f.name: hints.get(f.name) for f in dataclasses.fields(typing.cast(Any, node)) if f.init}


def _valid_keys(root: type | None, names: list[str]) -> list[str]:
    nodes: list = [root] if root is not None else []
    for part in names:
        anns = [_fields(n).get(part) for n in nodes]
        nodes = [m for a in anns if a is not None for m in models_of(a)]
    keys = [k for n in nodes for k in _fields(n)]
    return list(dict.fromkeys(keys))


def error_message(exc: ValidationError, prefix: str = "", root: type | None = None) -> str:
    """One line for the first error of ``exc``: ``<prefix>.<key>: <what is wrong>``.

    Args:
        exc: the validation error.
        prefix: key path of the validated mapping (``cases.with_nn``).
        root: the model validated, to list the valid keys beside an unknown one.
    """
    key, msg = error_parts(exc, root)
    key = ".".join(k for k in (prefix, key) if k).replace(".[", "[")
    return f"{key}: {msg}"


def error_parts(exc: ValidationError, root: type | None = None) -> tuple[str, str]:
    """(key relative to the validated mapping, what is wrong) of the first error of ``exc``."""
    err = _pick(exc.errors())
    loc = _clean_loc(err["loc"])
    key = key_path(loc)
    if err["type"] == "value_error":
        cause = (err.get("ctx") or {}).get("error")
        if isinstance(cause, SectionError):  # a chosen section's own error: its sub-key
            inner, what = error_parts(cause.error, cause.spec)
            return (f"{key}.{inner}" if key and inner else key or inner), what
        sub = getattr(cause, "key", None)
        if sub:
            key = f"{key}.{sub}" if key else sub
        msg = getattr(cause, "message", None) or (cause if cause is not None else err["msg"])
        return key, str(msg)
    # an unknown key of a section (``unexpected_keyword_argument``: of a core dataclass)
    if err["type"] in ("extra_forbidden", "unexpected_keyword_argument"):
        names = [p for p in loc if isinstance(p, str)]
        valid = _valid_keys(root, names[:-1])
        close = difflib.get_close_matches(names[-1], valid, n=1) if valid else []
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        return key, f"unknown key{hint}" + (f"; valid: {', '.join(valid)}" if valid else "")
    if err["type"] == "missing":
        return key, "required key is missing"
    got = err.get("input")
    shown = repr(got) if not isinstance(got, dict) else "a mapping"
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return key, f"{err['msg']} (got {shown})"


def per_axis(v: Any, n: int, key: str) -> np.ndarray:
    """(n,) float array from a scalar or n values.

    Raises:
        ConfigError: on ``key``, when v has neither 1 nor n values.
    """
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.shape != (n,):
        raise ConfigError(key, f"needs 1 or {n} values, got {a.size}")
    return a
