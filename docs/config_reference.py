"""The config reference, generated from the schema (``hybrid_impedance.schema.Case``).

Every key of a ``hic-run`` config, as a dotted path, with its type, its default and
its unit, read from the schema itself at build time so the page cannot drift from
the code: the fields of the pydantic sections (``Case`` and the sections it holds,
unions of sections included) and of the core's dataclasses that are sections
(``simulation.limits``, ``sensors``, ``robot.friction``, ...). Descriptions and
units come from each class's Google ``Attributes:`` block, a field's
``description``, or the comment beside the field in its class body; "—" where
the code says nothing.

Used by ``docs/gen_pages.py`` (the site's ``reference/config.md``) and by
``tests/test_docs.py`` (every key of every shipped config is in it). Run it to
print the page: ``python docs/config_reference.py``.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import inspect
import io
import json
import re
import textwrap
import tokenize
import types
import typing
from dataclasses import dataclass
from typing import Any

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

#: What a config file holds beside the base case's keys (``hybrid_impedance.schema.config``
#: reads them); the Experiment fields that a file never spells are left out.
FILE_KEYS = {
    "name": "the experiment's name: its run folder is `runs/<name>/`; each case is "
            "named by its key under `cases`",
    "cases": "named cases: each a mapping of overrides of any key below, merged "
             "recursively into the base case (no ``cases``: one case, ``default``)",
    "compare": "reference numbers printed beside a run's metrics: case name → "
               "{metric name: value} (``hic-run`` prints them, e.g. the paper's Table 1)",
}

_ATOM = r"(?:kg|m|s|rad|N|Hz)(?:[²³]|⁻¹|⁻²)?"
_UNIT = rf"{_ATOM}(?:[·/]{_ATOM})*"
_UNIT_SEGMENT = re.compile(rf"^({_UNIT}|control samples)(?:\s*(\(.*\)))?$")
_UNIT_PAREN = re.compile(rf"\(({_UNIT})\)")


@dataclass
class Row:
    """One key of the reference."""

    key: str          # dotted path from the file's root
    type: str
    default: str
    unit: str
    description: str
    section: str      # the class that holds the field
    variant: str = ""  # which member of a union of sections holds it ("" if no union)


def _is_section(tp: Any) -> bool:
    return isinstance(tp, type) and (issubclass(tp, BaseModel) or dataclasses.is_dataclass(tp))


def _choices(meta: Any) -> list[type]:
    """A registry choice's section types (every entry's), from ``Annotated`` metadata."""
    out: list[type] = []
    for m in meta:
        if hasattr(m, "spec_types"):
            out += [s for s in m.spec_types() if _is_section(s) and s not in out]
    return out


def _sections_of(annotation: Any, meta: Any = ()) -> list[type]:
    """The section types (pydantic models, dataclasses) that an annotation admits.

    ``meta``: the field's metadata, where pydantic keeps an ``Annotated``'s apart; a
    registry's choice there or in the annotation admits every entry's type (after the
    annotation's own).
    """
    out: list[type] = [annotation] if _is_section(annotation) else []
    args = typing.get_args(annotation)
    annotated = typing.get_origin(annotation) is typing.Annotated
    for arg in args[:1] if annotated else args:
        if typing.get_origin(annotation) in (list, dict, tuple):
            continue  # a section inside a list is not a key path
        out += [s for s in _sections_of(arg) if s not in out]
    return out + [s for s in _choices([*meta, *(args[1:] if annotated else ())])
                  if s not in out]


def _constraints(meta: list) -> list[str]:
    out = []
    for m in meta:
        for attr, sym in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            v = getattr(m, attr, None)
            if v is not None and isinstance(m, annotated_types.BaseMetadata | FieldInfo):
                out.append(f"{sym} {v:g}" if isinstance(v, int | float) else f"{sym} {v}")
        if isinstance(m, annotated_types.MinLen | annotated_types.MaxLen):
            pass  # lengths are rendered with the list
        if isinstance(m, FieldInfo):
            out += _constraints(list(m.metadata))
    return out


def _lengths(meta: list) -> tuple[int | None, int | None]:
    lo = hi = None
    for m in meta:
        if isinstance(m, annotated_types.MinLen):
            lo = m.min_length
        elif isinstance(m, annotated_types.MaxLen):
            hi = m.max_length
        elif isinstance(m, FieldInfo):
            a, b = _lengths(list(m.metadata))
            lo, hi = a if a is not None else lo, b if b is not None else hi
    return lo, hi


def type_name(tp: Any, meta: list | None = None) -> str:
    """A short readable form of an annotation: ``float > 0 | list[float > 0]``."""
    meta = list(meta or [])
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated:
        return type_name(args[0], meta + list(tp.__metadata__))
    if tp is type(None):
        return "null"
    if origin is typing.Literal:
        return " | ".join(f'"{a}"' if isinstance(a, str) else str(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(type_name(a) for a in args)
    if origin in (list, tuple) or tp in (list, tuple):
        lo, hi = _lengths(meta)
        if origin is tuple and args and Ellipsis not in args:
            lo = hi = len(args)
        item = type_name(args[0]) if args else "any"
        size = f" ({lo})" if lo is not None and lo == hi else (
            f" (≥ {lo})" if lo else "")
        return f"list[{item}]{size}"
    if origin is dict or tp is dict:
        return f"mapping {type_name(args[0])} → {type_name(args[1])}" if args else "mapping"
    if getattr(origin, "__name__", "") == "Callable" or tp is typing.Callable:
        return "callable (Python only)"
    if tp is Any:
        return "any"
    if isinstance(tp, type):
        name = {"float": "float", "int": "int", "str": "str", "bool": "bool",
                "ndarray": "array", "Path": "path"}.get(tp.__name__, tp.__name__)
        if not _is_section(tp) and tp.__name__ not in ("float", "int", "str", "bool",
                                                         "ndarray", "Path"):
            name += " (Python only)"
        cons = _constraints(meta)
        return f"{name} {', '.join(cons)}".strip()
    return str(tp).replace("typing.", "")


def _yaml_value(v: Any) -> str:
    if isinstance(v, BaseModel) or (dataclasses.is_dataclass(v) and not isinstance(v, type)):
        cls = type(v)
        try:
            same = v == cls()
        except Exception:  # noqa: BLE001 - a section without defaults
            same = False
        return f"`{cls.__name__}()` (keys below)" if same else f"`{v!r}`"
    if isinstance(v, enum.Enum):
        v = v.value
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, tuple):
        v = list(v)
    try:
        return f"`{json.dumps(v, ensure_ascii=False)}`"
    except TypeError:
        return f"`{v!r}`"


def _docs_of(cls: type) -> dict[str, str]:
    """Field → description, from the classes' ``Attributes:`` blocks and field comments.

    The class's own words come first, then those of its bases (a field inherited
    from ``_Axes`` is described where ``_Axes`` describes it).
    """
    out: dict[str, str] = {}
    own = [k for k in cls.__mro__
           if k not in (object, BaseModel) and k.__module__.startswith("hybrid_impedance")]
    for klass in own:
        for name, text in {**_comments(klass), **_attributes(klass)}.items():
            out.setdefault(name, text)
    # A field a base defines and only a sibling describes (``_Axes.Kd``, described by
    # ``HybridTask``, read by ``Task`` too): the sibling's words.
    for klass in own:
        for name in klass.__dict__.get("__annotations__", {}):
            if name in out:
                continue
            todo = list(klass.__subclasses__())
            while todo and name not in out:
                sub = todo.pop(0)
                text = _attributes(sub).get(name)
                if text:
                    out[name] = text
                todo += sub.__subclasses__()
    return out


def _attributes(cls: type) -> dict[str, str]:
    doc = inspect.cleandoc(cls.__dict__.get("__doc__") or "")
    out: dict[str, str] = {}
    lines = doc.splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip() == "Attributes:")
    except StopIteration:
        return out
    indent = None
    names: list[str] = []
    for ln in lines[start + 1:]:
        if not ln.strip():
            continue
        ind = len(ln) - len(ln.lstrip())
        if indent is None:
            indent = ind
        if ind < indent:
            break
        m = re.match(r"^([\w, ]+):\s*(.*)$", ln.strip()) if ind == indent else None
        if m:
            names = [n.strip() for n in m.group(1).split(",")]
            for n in names:
                out[n] = m.group(2)
        else:
            for n in names:
                out[n] += " " + ln.strip()
    return out


def _comments(cls: type) -> dict[str, str]:
    """``name: T = v  # comment`` lines of a class body: name → comment."""
    try:
        src = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    comments: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
    body = ast.parse(src).body[0]
    return {node.target.id: comments[node.lineno]
            for node in getattr(body, "body", [])
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
            and node.lineno in comments}


def unit_of(description: str) -> str:
    """The unit a description gives (``desired stiffness per axis, N/m (N·m/rad)``).

    The first comma- or semicolon-separated part that is a unit, with the
    parenthesis after it when that names another unit (``(N·m/rad)``); else a
    unit in parentheses anywhere (``(s²/m)``); else "".
    """
    text = rst_to_markdown(description).replace("whole control samples", "control samples")
    for seg in re.split(r"[,;:]\s+|\.\s+|\.$|,$", text):
        m = _UNIT_SEGMENT.match(seg.strip())
        if m:
            paren = m.group(2)
            if paren and re.search(rf"\b{_UNIT}\b", paren) and paren[1] not in "≥><≤":
                return f"{m.group(1)} {paren}"
            return m.group(1)
    m = _UNIT_PAREN.search(text)
    return m.group(1) if m else ""


def rst_to_markdown(text: str) -> str:
    """Docstring markup as Markdown: ````x```` → `x`, ``:class:`~a.B``` → `B`."""
    text = re.sub(r":\w+:`~?([^`]*)`",
                  lambda m: "`" + (m.group(1).rsplit(".", 1)[-1]
                                   if m.group(0).split("`")[1].startswith("~")
                                   else m.group(1)) + "`", text)
    return re.sub(r"``([^`]*)``", r"`\1`", text)


def _fields(cls: type) -> list[tuple[str, Any, list, Any, str | None]]:
    """(name, annotation, metadata, default, description) of a section's fields, in order.

    default is ``PydanticUndefined`` for a required key.
    """
    out = []
    if issubclass(cls, BaseModel):
        for name, f in cls.model_fields.items():
            if f.default_factory is not None:
                default = f.default_factory()  # type: ignore[call-arg]
            else:
                default = f.default
            out.append((name, f.annotation, list(f.metadata), default, f.description))
        return out
    hints = typing.get_type_hints(cls, include_extras=True)
    for f in dataclasses.fields(cls):
        if not f.init or f.name.startswith("_"):
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = PydanticUndefined
        out.append((f.name, hints.get(f.name, f.type), [], default, None))
    return out


def _walk(cls: type, prefix: str, variant: str, rows: list[Row], seen: tuple) -> None:
    if cls in seen:
        return
    docs = _docs_of(cls)
    for name, ann, meta, default, description in _fields(cls):
        key = f"{prefix}.{name}" if prefix else name
        text = rst_to_markdown(description or docs.get(name, ""))
        sections = _sections_of(ann, meta)
        if not text and len(sections) == 1:  # a section: what its class says it is
            text = rst_to_markdown(inspect.getdoc(sections[0]) or "").split("\n\n")[0]
            text = " ".join(text.split())
        rows.append(Row(
            key=key,
            type=type_name(ann, meta),
            default="required" if default is PydanticUndefined else _yaml_value(default),
            unit=unit_of(text) or "—",
            description=text or "—",
            section=cls.__name__,
            variant=variant,
        ))
        for sec in sections:
            _walk(sec, key, sec.__name__ if len(sections) > 1 else "", rows, seen + (cls,))


def rows() -> list[Row]:
    """Every key of a config file: ``name``, the base case's (recursively), ``cases``, ``compare``.

    (The docstring of the schema is the source; see the module docstring.)
    """
    from hybrid_impedance.schema import Case, Experiment

    out: list[Row] = []
    _walk(Case, "", "", out, ())
    # A file's `name` is the experiment's (a case's own name is its key under `cases`).
    out = [r for r in out if r.key not in FILE_KEYS]
    fields = Experiment.model_fields
    defaults = {"name": "the file's stem", "cases": "one case, `default`", "compare": "`{}`"}
    file_rows = {key: Row(key, type_name(fields[key].annotation), defaults[key], "—",
                          rst_to_markdown(text), "Experiment")
                 for key, text in FILE_KEYS.items()}
    return [file_rows["name"], *out, file_rows["cases"], file_rows["compare"]]


def keys() -> set[str]:
    """The dotted keys the reference documents."""
    return {r.key for r in rows()}


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown() -> str:
    """The reference page (Markdown)."""
    from hybrid_impedance.schema import Case

    out = [
        "# Config reference (generated)",
        "",
        "Every key of a `hic-run` config file, generated from the schema "
        f"(`{Case.__module__.split('.')[0]}.spec.Case` and the sections it holds) when "
        "this site was built, so it always matches the installed code. A config file "
        "holds the keys of a base case (every key below but `name`, `cases` and "
        "`compare`), and `cases`: each case's overrides of any of them, merged into the "
        "base (`cases: {with_nn: {compensator: {type: nn}}}`). The units, "
        "descriptions and defaults are what the code says; \"—\" where it says nothing. "
        "[config.md](../config.md) explains the keys with examples; "
        "[errors.md](../errors.md) what a wrong one reports.",
        "",
        "Where a key admits one of several sections (a *union*, such as `compensator`), "
        "the keys of each member are listed with the member's name in the *in* column. "
        "A type marked *(Python only)* is accepted from the Python API only and has no "
        "YAML form.",
        "",
    ]
    rs = rows()
    top = list(dict.fromkeys(r.key.split(".")[0] for r in rs))
    for section in top:
        group = [r for r in rs if r.key.split(".")[0] == section]
        out += [f"## `{section}`", "",
                "| key | type | default | unit | in | description |",
                "|-----|------|---------|------|----|-------------|"]
        for r in group:
            out.append(f"| `{r.key}` | {_cell(r.type)} | {_cell(r.default)} | "
                       f"{_cell(r.unit)} | {r.variant or r.section} | {_cell(r.description)} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(markdown())
