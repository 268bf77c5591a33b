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

Like :mod:`~hybrid_impedance.schema.config`, this module is part of the config layer:
it is the only place where a sweep file becomes objects.
"""

from ...schema.sweep import SweepSpec
from .execute import (
           case_rows,
           connect,
           default_workers,
           error_fields,
           failed_rows,
           run_payloads,
           run_point,
           run_sweep,
           security_from_files,
)
from .points import Sweep, apply_assignments, load_sweep, make_points, parse_sweep
from .table import failure_summary, point_table, table, write_csv, write_parquet

__all__ = ["Sweep", "SweepSpec", "apply_assignments", "case_rows", "connect", "default_workers",
           "error_fields", "failed_rows", "failure_summary", "load_sweep", "make_points",
           "parse_sweep", "point_table", "run_payloads", "run_point", "run_sweep",
           "security_from_files", "table", "write_csv", "write_parquet"]
