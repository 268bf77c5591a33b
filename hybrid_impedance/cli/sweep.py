"""``hic-sweep SWEEP``: run a parameter sweep and write a sweep folder.

SWEEP is a YAML file or the name of a shipped sweep (``hic-sweep
sweep_uncertainty``; ``hic-sweep --list`` shows them).

The folder (``runs/<sweep name>/`` unless ``--out``) is built under
``<out>.partial/`` and renamed into place when complete, like ``hic-run``'s;
while it runs, every finished point is appended to ``rows.jsonl`` there, so
an interrupted sweep keeps what it had computed.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from ..errors import ConfigError
from .guard import add_shipped_argument, add_version, guarded_main, listed


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hic-sweep",
        description="Run every case of an experiment at each point of a grid or Monte Carlo "
                    "sweep over config values, in parallel.")
    add_shipped_argument(parser, "sweep", "sweep",
                         "sweep file (YAML), or the name of a shipped sweep (see --list)")
    parser.add_argument("--out", help="sweep folder (default: runs/<sweep name>)")
    parser.add_argument("--force", action="store_true", help="replace an existing folder")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: all cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on a Dask distributed cluster (tcp://host:8786, or "
                             "tls://host:8786 with the --tls-* files or the Dask config's)")
    parser.add_argument("--tls-ca-file", metavar="PEM",
                        help="with a tls:// --scheduler: the CA that signed the cluster's "
                             "certificates")
    parser.add_argument("--tls-cert", metavar="PEM", help="this client's TLS certificate")
    parser.add_argument("--tls-key", metavar="PEM", help="this client's TLS private key")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-figure", action="store_true", help="skip the summary figure")
    parser.add_argument("--dry-run", action="store_true",
                        help="validate the sweep, print its points and exit")
    add_version(parser)
    return parser


def _write_results(sweep, rows: list[dict], partial: Path, args, workers, elapsed: float
                   ) -> tuple[int, bool]:
    """Tables, configs, meta.json and the figure into ``partial``: (rows ok, parquet written)."""
    from ..experiment.run_folder import provenance
    from ..files import atomic_write
    from ..schema.config import dump_resolved, parse_config
    from ..schema.yaml import dump_yaml
    from ..studies.sweep import table, write_csv, write_parquet

    cols, data = table(sweep, rows)
    write_csv(partial / "results.csv", cols, data)
    parquet = write_parquet(partial / "results.parquet", cols, data)
    base = parse_config(sweep.config_data, sweep.config_path.parent, name=sweep.config_path.stem)
    atomic_write(partial / "base_config.yaml", dump_resolved(base))
    spec = sweep.spec.model_dump(mode="json", exclude_none=True)
    spec.update(name=sweep.name, config="base_config.yaml")
    atomic_write(partial / "sweep.yaml", dump_yaml(spec))
    n_ok = sum(r["status"] == "ok" for r in rows)
    meta = {"sweep": sweep.name, "source": str(sweep.source) if sweep.source else None,
            "base_config": str(sweep.config_path), "sweep_sha256": sweep.hash(),
            "points": len(sweep.points), "cases": sweep.cases, "rows": len(rows),
            "rows_ok": n_ok, "executor": {"scheduler": args.scheduler, "workers": workers,
                                         "tls": str(args.scheduler or "").startswith("tls://")},
            "wall_s": elapsed, **provenance(base.hash(), sweep.spec.seed)}
    atomic_write(partial / "meta.json", json.dumps(meta, indent=2) + "\n")
    if not args.no_figure:
        from ..viz.summary import sweep_figure

        s = sweep.spec.summary
        x = s.x
        if x is None:  # the first parameter whose values are all numbers
            x = next((c for c in sweep.columns if all(
                isinstance(p[c], int | float) and not isinstance(p[c], bool)
                for p in sweep.points)), None)
        sweep_figure(rows, x, s.metrics, sweep.cases, partial / "summary.png", log_y=s.log_y,
                     title=f"sweep {sweep.name}")
    return n_ok, parquet


def _start(args, sweep):
    """Check the output and cluster options, connect, and make the partial folder.

    Returns (out, partial, client): the sweep folder, where it is written
    first, and the Dask client (None for local processes).
    """
    from ..files import atomic_write
    from ..studies.sweep import connect, security_from_files

    out = Path(args.out) if args.out else Path("runs") / sweep.name
    if out.exists() and not args.force:
        raise ConfigError("--out", f"sweep folder {out} exists; pass --force to replace it")
    tls_files = (args.tls_ca_file, args.tls_cert, args.tls_key)
    if any(tls_files) and not args.scheduler:
        raise ConfigError("--tls-ca-file/--tls-cert/--tls-key", "only apply with --scheduler")
    # fail before writing
    client = connect(args.scheduler, security_from_files(*tls_files)) if args.scheduler \
        else None
    partial = out.with_name(f"{out.name}.partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    atomic_write(partial / "PARTIAL", "this sweep folder is incomplete (interrupted or "
                 "failed); rows.jsonl holds the points that finished\n")
    return out, partial, client


def _dry_run(sweep) -> int:
    """``--dry-run``: the points and the count of runs, nothing run; the exit code."""
    from ..studies.sweep import point_table

    print(point_table(sweep))
    print(f"\n{len(sweep.points)} point(s) × {len(sweep.cases)} case(s) "
          f"({', '.join(sweep.cases)}) = {len(sweep.points) * len(sweep.cases)} run(s)")
    return 0


def _announce(sweep, scheduler: str | None, workers: int | None) -> None:
    """Say on stderr where the sweep runs, and warn of the points that cannot."""
    where = f"Dask scheduler {scheduler}" if scheduler else f"{workers} local process(es)"
    print(f"hic-sweep: {len(sweep.points)} point(s) × {len(sweep.cases)} case(s) on {where}",
          file=sys.stderr, flush=True)
    if sweep.invalid:
        print(f"hic-sweep: warning: {len(sweep.invalid)} point(s) have an invalid config and "
              f"are recorded as failed; first: point {min(sweep.invalid)}: "
              f"{sweep.invalid[min(sweep.invalid)][1]}", file=sys.stderr, flush=True)


def run(argv: list[str] | None = None) -> int:
    """``hic-sweep``'s work, given its arguments; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    if listed(parser, args, "sweep", "sweep"):
        return 0
    from ..schema.config import resolve_config

    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", f"must be at least 1, got {args.workers}")

    from ..experiment.run_folder import replace_dir
    from ..studies.sweep import default_workers, failure_summary, load_sweep, run_sweep

    sweep = load_sweep(resolve_config(args.sweep, "sweep"))
    if args.dry_run:
        return _dry_run(sweep)
    out, partial, client = _start(args, sweep)
    log = open(partial / "rows.jsonl", "a")  # noqa: SIM115 (closed below)
    finished: list[int] = []

    def on_point(i: int, rows: list[dict]) -> None:
        log.write("".join(json.dumps(r) + "\n" for r in rows))
        log.flush()
        finished.append(i)

    workers = None if args.scheduler else (args.workers or default_workers())
    _announce(sweep, args.scheduler, workers)
    t0 = time.perf_counter()
    try:
        rows = run_sweep(sweep, workers=workers, scheduler=client,
                         progress=not args.no_progress, on_point=on_point)
    except KeyboardInterrupt:
        print(f"hic-sweep: interrupted; the {len(finished)} finished point(s) are in "
              f"{partial / 'rows.jsonl'}", file=sys.stderr)
        return 130
    finally:
        log.close()
        if client is not None:
            client.close()
    elapsed = time.perf_counter() - t0
    n_ok, parquet = _write_results(sweep, rows, partial, args, workers, elapsed)
    (partial / "rows.jsonl").unlink()
    (partial / "PARTIAL").unlink()
    replace_dir(partial, out)

    files = "results.csv" + (", results.parquet" if parquet else "")
    print(f"{len(rows)} row(s), {n_ok} ok, in {elapsed:.1f} s; {files} in {out}/")
    problems = failure_summary(rows)
    for line in problems:
        print(f"hic-sweep: failed: {line}", file=sys.stderr)
    return 3 if problems else 0


def main(argv: list[str] | None = None) -> int:
    """``hic-sweep``: exit code 0, 2 (bad input), 130 (interrupted) or 1."""
    return guarded_main("hic-sweep", run, argv, "interrupted")


if __name__ == "__main__":
    sys.exit(main())
