"""The sweep's results: one row per point and case, as CSV and Parquet, and what failed."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence

from ...schema.sweep import ID_COLUMNS, METRIC_COLUMNS, STATUS_COLUMNS, TIME_COLUMNS
from .points import Sweep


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
    """(columns, rows as lists).

    A parameter column whose values are not all numbers (or all strings) holds JSON text
    in every row.
    """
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

    from ...files import atomic_write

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

    from ...files import atomic_write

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
