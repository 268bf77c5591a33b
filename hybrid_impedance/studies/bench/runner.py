"""Running the benchmark's grid: the worker, the resumable journal, the result files.

Each point runs in a worker (:func:`run_bench_point`, on the sweep's executor
:func:`~hybrid_impedance.studies.sweep.run_payloads`: local processes or Dask) and
comes back as one row per compensator, with a downsampled normal-force trace
per run. As each point ends, this process writes its traces
(``traces/<point>.npz``) and appends its rows to ``journal.jsonl`` (one JSON
line per point, flushed and fsynced): an interrupted run loses no finished
point, and running the same grid again into the same folder skips them.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError
from ...schema.config import merge, parse_config
from ..sweep import case_rows, failed_rows, run_payloads
from .grid import Grid, Point

__all__ = ["DETERMINISTIC_EXCLUDE", "EXECUTOR_ERRORS", "JOURNAL", "TRACE_SAMPLES", "BenchResult",
           "check_out", "columns", "finish_rows", "read_journal", "run_bench", "run_bench_point",
           "write_outputs"]

JOURNAL = "journal.jsonl"
#: Error types of a point that the executor lost (not journaled: a resume reruns it).
EXECUTOR_ERRORS = ("BrokenProcessPool", "KilledWorker", "CancelledError", "CommClosedError")
#: Samples kept of each run's normal-force trace (``traces/<point>.npz``).
TRACE_SAMPLES = 300
#: Columns that are timings, not results (left out when two runs are compared).
DETERMINISTIC_EXCLUDE = ("wall_s", "loop_s", "loop_us", "cost_us", "baseline_loop_s")


# --------------------------------------------------------------------------- the worker


def _trace(result) -> dict | None:
    """f_e and f_d on the first force axis, every k-th sample (≤ TRACE_SAMPLES)."""
    axes = np.flatnonzero(result.force_mask)
    if not len(axes) or not len(result.t):
        return None
    step = max(1, -(-len(result.t) // TRACE_SAMPLES))
    a = int(axes[0])
    return {"t": result.t[::step].tolist(), "f_e": result.f_e[::step, a].tolist(),
            "f_d": result.f_d[::step, a].tolist()}


#: What this process has warmed up: (engine, compensators) (see :func:`_warm_up`).
_WARMED: set[tuple[str, tuple[str, ...]]] = set()
WARM_UP_SAMPLES = 20


def _warm_up(payload: dict) -> None:
    """Once per process and engine: run every case for a few samples, untimed.

    The first call of each numba kernel in a process loads it from the cache
    (or compiles it); without this, the first point a worker runs would charge
    that to its first case's ``loop_s`` (the baseline's, making every other
    compensator's cost look negative there).
    """
    from ...experiment.run import run_case

    plant = payload["config"].get("plant") or {}
    engine = str(plant.get("engine", "pinocchio")) if isinstance(plant, dict) else "?"
    key = (engine, tuple(payload["cases"]))
    if key in _WARMED:
        return
    _WARMED.add(key)
    sim = payload["config"].get("simulation") or {}
    short = WARM_UP_SAMPLES * float(sim.get("control_period", 0.001))
    try:
        cfg = parse_config(merge(payload["config"], {"simulation": {"duration": short}}),
                           payload["base_dir"], name=payload["name"])
        cache: dict = {}
        for name in payload["cases"]:
            try:
                run_case(cfg.cases[name], cache=cache)
            except Exception:  # noqa: S112 (the timed run reports it)
                continue
    except Exception:  # noqa: S110 (the timed run reports it)
        pass


def run_bench_point(payload: dict) -> list[dict]:
    """Run every compensator of one benchmark point; one row per compensator (plain data).

    Like :func:`~hybrid_impedance.studies.sweep.run_point` (a case that raises is an
    ``error`` row and the others still run; a fault keeps the metrics of the
    samples it has), plus per row ``loop_s`` (the closed-loop simulation's wall
    time, :attr:`~hybrid_impedance.experiment.run.CaseRun.loop_s`),
    ``baseline_loop_s`` and ``baseline_samples`` (the shared uncompensated
    run's), and ``trace`` (the downsampled normal force, for the figures).
    """
    from ...experiment.run import BASELINE_LOOP_S

    t0 = time.perf_counter()
    try:
        cfg = parse_config(payload["config"], payload["base_dir"], name=payload["name"])
    except Exception as exc:
        return failed_rows(payload, exc, time.perf_counter() - t0)
    _warm_up(payload)
    cache: dict = {}
    rows = case_rows(payload, cfg.cases, cache, extra=lambda run: (
        {"loop_s": None, "trace": None} if run is None
        else {"loop_s": run.loop_s, "trace": _trace(run.result)}), share_built=True)
    base = [(k, v) for k, v in cache.items() if isinstance(k, tuple) and k[0] == BASELINE_LOOP_S]
    b_s = base[0][1] if base else None
    b_n = len(cache[base[0][0][1]].t) if base else None
    for row in rows:
        row.update(baseline_loop_s=b_s, baseline_samples=b_n)
    return rows


# --------------------------------------------------------------------------- the rows


def finish_rows(point: Point, rows: list[dict]) -> list[dict]:
    """A worker's rows as the table's: the point's columns, ``compensator``, the cost.

    ``loop_us`` = loop_s / samples × 10⁶, µs of closed loop per control period;
    ``cost_us`` = loop_us − the uncompensated run's loop_us at the same point
    (= (loop_s − loop_s of none) / samples × 10⁶ when both ran every sample;
    per sample, so a run that stopped on a fault is compared fairly).
    """
    out = []
    for r in rows:
        r = dict(r)
        r.pop("point", None)
        r.pop("trace", None)
        comp = r.pop("case")
        loop_s, n = r.get("loop_s"), r.get("samples")
        b_s, b_n = r.pop("baseline_loop_s", None), r.pop("baseline_samples", None)
        loop_us = loop_s / n * 1e6 if loop_s is not None and n else None
        base_us = b_s / b_n * 1e6 if b_s is not None and b_n else None
        cost = loop_us - base_us if loop_us is not None and base_us is not None else None
        out.append({**point.describe(), "compensator": comp, **r, "loop_us": loop_us,
                    "cost_us": cost, "baseline_loop_s": b_s})
    return out


def _write_traces(folder: Path, point: Point, rows: list[dict]) -> None:
    from ...files import atomic_write

    arrays: dict[str, Any] = {}
    for r in rows:
        tr = r.get("trace")
        if tr:
            arrays[f"t/{r['case']}"] = np.asarray(tr["t"], dtype=np.float32)
            arrays[f"f_e/{r['case']}"] = np.asarray(tr["f_e"], dtype=np.float32)
            arrays[f"f_d/{r['case']}"] = np.asarray(tr["f_d"], dtype=np.float32)
    if arrays:
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write(folder / f"{point.file_key}.npz", buf.getvalue())


# --------------------------------------------------------------------------- the journal


def read_journal(path: Path) -> tuple[dict | None, dict[str, list[dict]]]:
    """(header, point key → rows) of a journal; a torn last line is cut off the file."""
    if not path.exists():
        return None, {}
    raw = path.read_bytes()
    good = raw[:raw.rfind(b"\n") + 1]
    if len(good) != len(raw):  # a line the interrupted run was writing
        with open(path, "r+b") as f:
            f.truncate(len(good))
    header, done = None, {}
    for i, line in enumerate(good.decode().splitlines()):
        rec = json.loads(line)
        if i == 0:
            header = rec
        else:
            done[rec["point"]] = rec["rows"]
    return header, done


class _Journal:
    def __init__(self, path: Path, header: dict | None):
        new = not path.exists() or path.stat().st_size == 0
        self.f = open(path, "a")  # noqa: SIM115 (closed by close())
        if new:
            self.write(header)

    def write(self, rec: Any) -> None:
        self.f.write(json.dumps(rec, default=str) + "\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        self.f.close()


def check_out(grid: Grid, out: str | os.PathLike, force: bool = False) -> None:
    """Refuse a folder that holds another grid's journal, or files that are no journal.

    Raises:
        ConfigError: (unless ``force``) one line saying so and how to go on.
    """
    out = Path(out)
    if force or not out.exists():
        return
    header = None
    journal = out / JOURNAL
    if journal.exists():
        with open(journal) as f:
            first = f.readline()
        try:
            header = json.loads(first)
        except ValueError:
            header = {}
    h = grid.hash()
    if header is not None and header.get("hash") != h:
        raise ConfigError("--out", f"{out} holds the journal of another grid (hash "
                          f"{str(header.get('hash'))[:12]}, this one {h[:12]}); pass --force "
                          "to discard it, or another --out")
    if header is None and any(out.iterdir()):
        raise ConfigError("--out", f"{out} exists and holds no hic-bench journal; pass --force "
                          "to replace it, or another --out")


class BenchResult:
    """What :func:`run_bench` did: the rows (grid order), how many points ran now."""

    def __init__(self, rows: list[dict], ran: int, skipped: int, wall_s: float):
        self.rows, self.ran, self.skipped, self.wall_s = rows, ran, skipped, wall_s


def run_bench(grid: Grid, out: str | os.PathLike, *, workers: int | None = None,
              scheduler=None, progress: bool = True, force: bool = False,
              on_point: Callable[[Point, list[dict]], None] | None = None) -> BenchResult:
    """Run the points of ``grid`` not yet in ``out``'s journal; return every row.

    Args:
        out: the benchmark folder (created): ``journal.jsonl``, ``traces/``.
        workers, scheduler: as :func:`~hybrid_impedance.studies.sweep.run_payloads`.
        force: discard what ``out`` holds (another grid's journal) and start afresh.
        on_point: called with (point, its finished rows) after they are journaled.

    Raises:
        ConfigError: ``out`` holds the journal of another grid (and not ``force``).
        KeyboardInterrupt: interrupted; every finished point is in the journal.
    """
    out = Path(out)
    journal = out / JOURNAL
    h = grid.hash()
    check_out(grid, out, force)
    if force and out.exists():
        shutil.rmtree(out)
    header, done = read_journal(journal)
    (out / "traces").mkdir(parents=True, exist_ok=True)
    log = _Journal(journal, {"journal": "hic-bench", "hash": h, "grid": grid.description()})
    by_index = {p.index: p for p in grid.points}
    todo = sorted((p for p in grid.points if p.key not in done), key=lambda p: -p.cost)
    skipped = len(grid.points) - len(todo)

    def finished(i: int, rows: list[dict]) -> None:
        p = by_index[i]
        _write_traces(out / "traces", p, rows)
        table_rows = finish_rows(p, rows)
        if not all(r.get("error_type") in EXECUTOR_ERRORS for r in rows):
            log.write({"point": p.key, "rows": table_rows})
        # else the executor failed, not the point (a worker killed by the same Ctrl-C):
        # in this run's tables, not in the journal, so that running again retries it
        done[p.key] = table_rows
        if on_point is not None:
            on_point(p, table_rows)

    t0 = time.perf_counter()
    try:
        run_payloads([grid.payload(p) for p in todo], fn=run_bench_point, workers=workers,
                     scheduler=scheduler, progress=progress, on_point=finished,
                     desc="hic-bench", key="hic-bench")
    finally:
        log.close()
    rows = [r for p in grid.points for r in done.get(p.key, [])]
    return BenchResult(rows, len(todo), skipped, time.perf_counter() - t0)


# --------------------------------------------------------------------------- the files


def _cell(v: Any) -> Any:
    if v is None or isinstance(v, bool | int | float | str):
        return v
    return json.dumps(v, sort_keys=True)


def columns(rows: list[dict]) -> list[str]:
    """The table's columns: the point's, the status, every metric, the timings."""
    first = ["arm", "scenario", "variant", "values", "seed", "compensator", "status",
             "error_type", "error"]
    last = ["wall_s", "loop_s", "loop_us", "cost_us", "baseline_loop_s"]
    middle = [k for r in rows for k in r if k not in first and k not in last]
    return first + list(dict.fromkeys(middle)) + last


def write_outputs(grid: Grid, rows: list[dict], out: str | os.PathLike, *,
                  figures: bool = True) -> list[str]:
    """Write ``results.csv``, ``results.parquet``, ``leaderboard.md`` and the figures.

    The leaderboard has the robustness envelope when the grid has its
    scenarios. Returns the files' names.
    """
    from ...files import atomic_write
    from ..sweep import write_csv, write_parquet
    from .envelope import envelope, envelope_markdown
    from .leaderboard import group_stats, leaderboard_markdown

    out = Path(out)
    cols = columns(rows)
    data = [[_cell(r.get(c)) for c in cols] for r in rows]
    write_csv(out / "results.csv", cols, data)
    files = ["results.csv"]
    if write_parquet(out / "results.parquet", cols, data):
        files.append("results.parquet")
    env = envelope(rows, grid.compensators)
    stats = group_stats(rows, grid.compensators)  # once: its bootstraps are the cost
    atomic_write(out / "leaderboard.md", leaderboard_markdown(rows, grid.compensators,
                                                              envelope_markdown(env), stats))
    files.append("leaderboard.md")
    if figures:
        from .figures import write_figures

        files += write_figures(grid, rows, out, env, stats)
    return files
