"""Declared workspaces: a flat float64 record as named fields with sizes, declared once.

A :class:`Layout` lists its fields in order, each with a size that is a sum of
terms in the record's dimensions (n joints, m task axes; see :data:`DIMS`)::

    STEP = Layout("step", ("tau", "n"), ("x", "m"), ("sigma_min", 1))

The Python side takes slices from it (``STEP.slice("x", n=2, m=2)``,
``STEP.size(n=2, m=2)``); a kernel takes its offsets from the same declaration,
with :func:`offsets` on the layout's ``spec`` (a constant array, frozen into the
compiled code) and the field's index in ``fields`` (a named tuple of ints)::

    o = offsets(_STEP_SPEC, n, m)          # (fields + 1,) start offsets, then the end
    x = part(out, o, STEP_F.x)             # out[o[x]:o[x + 1]]
    out[o[STEP_F.sigma_min]] = s

so no kernel writes an offset by hand. A field of size 0 is allowed (an empty
view).
"""

from __future__ import annotations

import builtins
from collections import namedtuple
from typing import Any

import numpy as np

from . import kernel

__all__ = ["DIMS", "Layout", "field", "offsets", "part", "start"]


#: The dimensions a size may use, in the order of a spec row's coefficients: a
#: constant, n (joints), m (task axes), n·m, n·n, m·m, s (the environment's states),
#: h (a network's hidden units) and h·m.
DIMS = ("1", "n", "m", "n*m", "n*n", "m*m", "s", "h", "h*m")


def _coefficients(size: int | str | Layout) -> list[int]:
    """A field's size as a row of :data:`DIMS` coefficients.

    The size is an int, a '+'-sum of :data:`DIMS` terms with integer factors, or a
    whole :class:`Layout` (a record nested as one field).
    """
    if isinstance(size, Layout):
        return [int(c) for c in size.spec.sum(axis=0)]
    row = [0] * len(DIMS)
    if isinstance(size, int):
        row[0] = size
        return row
    for term in size.replace(" ", "").split("+"):
        parts = term.split("*")
        factor = int(np.prod([int(p) for p in parts if p.isdigit()]))
        dim = "*".join(p for p in parts if not p.isdigit()) or "1"
        if dim not in DIMS:
            raise ValueError(f"layout size {size!r}: unknown term {term!r}; use {DIMS}")
        row[DIMS.index(dim)] += factor
    return row


class Layout:
    """A record's fields in order, each with its size (see the module's docstring).

    Args:
        name: the record's name (for messages).
        fields: (name, size) pairs; size an int, a sum of :data:`DIMS` terms
            ("n", "m", "n*m", "2*n + 3", …), or a Layout (a record nested as one field).

    Attributes:
        names: the field names in order.
        spec: (fields, 6) int64, each field's size coefficients (:data:`DIMS`).
        fields: a named tuple of the fields' indices (for the kernels).
    """

    def __init__(self, name: str, *fields: tuple[str, int | str | Layout]):
        self.name = name
        self.names: tuple[str, ...] = tuple(f for f, _ in fields)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"layout {name}: a field is declared twice")
        self.spec = np.array([_coefficients(s) for _, s in fields], dtype=np.int64)
        self.fields: Any = namedtuple(f"{name.title()}Fields", self.names)(*range(len(fields)))
        self._starts: Any = namedtuple(f"{name.title()}Starts", (*self.names, "end"))  # type: ignore[misc]

    def offsets(self, n: int = 0, m: int = 0, s: int = 0, h: int = 0) -> np.ndarray:
        """(fields + 1,) the start offset of each field, then the record's size."""
        return offsets(self.spec, n, m, s, h)

    def size(self, n: int = 0, m: int = 0, s: int = 0, h: int = 0) -> int:
        """The record's length for n joints, m task axes, s environment states, h units."""
        return int(self.offsets(n, m, s, h)[-1])

    def slice(self, field: str, n: int = 0, m: int = 0, s: int = 0, h: int = 0) -> slice:
        """The slice of one field in the record."""
        o, i = self.offsets(n, m, s, h), self.names.index(field)
        return slice(int(o[i]), int(o[i + 1]))

    def slices(self, n: int = 0, m: int = 0, s: int = 0,
               h: int = 0) -> dict[str, builtins.slice]:
        """Every field's slice, by name."""
        o = self.offsets(n, m, s, h)
        return {f: slice(int(o[i]), int(o[i + 1])) for i, f in enumerate(self.names)}

    def starts(self, n: int = 0, m: int = 0, s: int = 0, h: int = 0) -> Any:
        """A named tuple of every field's start offset (Python ints), then ``end``, the size."""
        return self._starts(*(int(v) for v in self.offsets(n, m, s, h)))

    def views(self, a: np.ndarray, n: int = 0, m: int = 0, s: int = 0,
              h: int = 0) -> dict[str, np.ndarray]:
        """Every field of the record a as a view, by name."""
        return {f: a[sl] for f, sl in self.slices(n, m, s, h).items()}


@kernel
def offsets(spec, n, m, s=0, h=0):  # pragma: no cover - compiled
    """(fields + 1,) int64 start offsets of a layout's fields, then its end.

    For n joints, m task axes, s environment states and h hidden units (:data:`DIMS`).
    """
    dims = (1, n, m, n * m, n * n, m * m, s, h, h * m)
    o = np.empty(spec.shape[0] + 1, dtype=np.int64)
    o[0] = 0
    for i in range(spec.shape[0]):
        size = 0
        for d in range(9):
            size += spec[i, d] * dims[d]
        o[i + 1] = o[i] + size
    return o


@kernel
def part(a, o, i):  # pragma: no cover - compiled
    """Field i of record a (1-D) under offsets o: a[o[i]:o[i + 1]]."""
    return a[o[i]:o[i + 1]]


@kernel
def start(spec, i, n, m, s=0, h=0):  # pragma: no cover - compiled
    """The start offset of field i (``offsets(spec, …)[i]``, without allocating an array)."""
    dims = (1, n, m, n * m, n * n, m * m, s, h, h * m)
    o = 0
    for f in range(i):
        for d in range(9):
            o += spec[f, d] * dims[d]
    return o


@kernel
def field(a, spec, i, n, m, s=0, h=0):  # pragma: no cover - compiled
    """Field i of record a (1-D) under the layout spec: ``part(a, offsets(spec, …), i)``.

    For a kernel that reads a few fields of a record whose offsets it does not keep:
    an array of offsets is an allocation, which costs more than these sums.
    """
    dims = (1, n, m, n * m, n * n, m * m, s, h, h * m)
    o = start(spec, i, n, m, s, h)
    size = 0
    for d in range(9):
        size += spec[i, d] * dims[d]
    return a[o:o + size]
