"""``hic-bench``: the compensator benchmark over arms × scenarios × variants × seeds.

Every point (arm, scenario, variant, seed) runs every compensator; the folder
(``runs/bench`` unless ``--out``) gets ``journal.jsonl`` (one line per finished
point: an interrupted run resumes where it stopped when run again),
``traces/``, ``results.csv``, ``results.parquet``, ``leaderboard.md`` and
``figures/`` (docs/benchmark.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import ConfigError
from .guard import add_version, guarded_main


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hic-bench",
        description="Benchmark the compensators: every arm × scenario × variant × seed, each "
                    "with every compensator; resumable; a leaderboard and figures.")
    p.add_argument("--arms", nargs="+", metavar="CFG",
                   help="arm configs: shipped names or paths (default: paper ur5_wall "
                        "panda_wall)")
    p.add_argument("--compensators", nargs="+", metavar="NAME",
                   help="registered compensators (default: all)")
    p.add_argument("--scenarios", nargs="+", metavar="NAME",
                   help="registered scenarios (default: all)")
    p.add_argument("--seeds", type=int, default=None,
                   help="seeds 0..N-1 (default 20; 0 is the paper's +20 %%, the others draw "
                        "the model error, plant friction and wall stiffness, each with its "
                        "own sensor-noise and network streams; at most 1000: the gain "
                        "tuning's seeds are 1000 and above)")
    p.add_argument("--error", type=float, default=0.2,
                   help="the model error's size: factors drawn in 1 ± ERROR (default 0.2)")
    p.add_argument("--controller-option", nargs="+", metavar="LAYER", dest="layers",
                   help="also run every compensator with these passivity layers on: "
                        "passivity (energy tank), guard (oscillation guard), both; "
                        "cases <name>+tank, +guard, +tank+guard (docs/passivity.md)")
    p.add_argument("--rehearsal", choices=("fair", "paper"), default="fair",
                   help="what a compensator that learns or identifies off-line (nn, "
                        "identified) rehearses on: fair (default: another reference and "
                        "seed on the same plant, never the scored run) or paper (the "
                        "scored point's own uncompensated run, the paper's procedure)")
    p.add_argument("--quick", action="store_true",
                   help="the smoke grid: 1 seed, each scenario's first and last variant, "
                        "1 s runs")
    p.add_argument("--engine", choices=("pinocchio", "mujoco"),
                   help="force this plant engine on every arm")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask scheduler")
    p.add_argument("--out", help="benchmark folder (default: runs/bench)")
    p.add_argument("--force", action="store_true",
                   help="discard what --out holds (another grid's journal) and start afresh")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--list", action="store_true",
                   help="list the scenarios, compensators and shipped arms, and exit")
    p.add_argument("--dry-run", action="store_true",
                   help="validate the grid, print its size and exit")
    add_version(p)
    return p


def _list() -> str:
    from ..registry import COMPENSATORS, SCENARIOS
    from ..schema.config import description, shipped_configs
    from ..studies.bench.grid import DEFAULT_ARMS

    lines = ["scenarios:"]
    for name in SCENARIOS.names():
        spec = SCENARIOS.entry(name).spec
        need = getattr(spec, "engine", None)
        engine = f" [needs plant.engine {need}]" if need else ""
        lines.append(f"  {name:<14} {getattr(spec, 'summary', '')}{engine}")
    lines += ["compensators:", "  " + " ".join(COMPENSATORS.names()),
              "arms (shipped configs; default: " + " ".join(DEFAULT_ARMS) +
              "; or any config path):"]
    for name, path in shipped_configs("config").items():
        lines.append(f"  {name:<14} {description(path)}")
    return "\n".join(lines)


def run(argv: list[str] | None = None) -> int:
    """``hic-bench``'s work, given its arguments; returns the exit code."""
    args = _parser().parse_args(argv)
    if args.list:
        print(_list())
        return 0
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", f"must be at least 1, got {args.workers}")
    from ..studies.bench.grid import DEFAULT_SEEDS, build_grid

    seeds = DEFAULT_SEEDS if args.seeds is None else args.seeds
    grid = build_grid(args.arms, args.scenarios, args.compensators, seeds,
                      error=args.error, engine=args.engine, quick=args.quick,
                      layers=args.layers, rehearsal=args.rehearsal)
    if args.dry_run:
        print(grid.summary())
        return 0
    from ..experiment.run_folder import provenance
    from ..files import atomic_write
    from ..studies.bench.runner import check_out, run_bench, write_outputs
    from ..studies.sweep import connect, default_workers

    out = Path(args.out) if args.out else Path("runs") / "bench"
    check_out(grid, out, args.force)  # before connecting or saying anything
    client = connect(args.scheduler) if args.scheduler else None
    workers = None if client is not None else (args.workers or default_workers())
    where = f"Dask scheduler {args.scheduler}" if client else f"{workers} local process(es)"
    print(f"hic-bench: {len(grid.points)} point(s) × {len(grid.compensators)} compensator(s) "
          f"on {where}", file=sys.stderr, flush=True)
    finished = [0]
    try:
        res = run_bench(grid, out, workers=workers, scheduler=client,
                        progress=not args.no_progress, force=args.force,
                        on_point=lambda p, rows: finished.__setitem__(0, finished[0] + 1))
    except KeyboardInterrupt:
        print(f"hic-bench: interrupted; {finished[0]} point(s) finished now are in "
              f"{out / 'journal.jsonl'}; run the same command again to continue",
              file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    files = write_outputs(grid, res.rows, out, figures=not args.no_figures)
    meta = {"grid_sha256": grid.hash(), "points": len(grid.points), "runs": len(res.rows),
            "ran_now": res.ran, "resumed": res.skipped, "wall_s": res.wall_s,
            "executor": {"scheduler": args.scheduler, "workers": workers},
            **provenance(grid.hash(), None)}
    atomic_write(out / "meta.json", json.dumps(meta, indent=2, default=str) + "\n")
    return _report(res.rows, res.ran, res.skipped, res.wall_s, files, out)


def _report(rows: list[dict], ran: int, skipped: int, wall_s: float, files: list[str],
            out: Path) -> int:
    """Print what ran and the first rows that are not ok; exit 3 if one was unexpected."""
    n_ok = sum(r["status"] == "ok" for r in rows)
    print(f"{len(rows)} run(s), {n_ok} ok ({ran} point(s) run, {skipped} resumed) "
          f"in {wall_s:.1f} s; {', '.join(files[:3])} in {out}/")
    bad = [r for r in rows if r["status"] != "ok"]
    if not bad:
        return 0
    from ..studies.bench.expected import unexpected

    worse = unexpected(bad)
    ids = {id(r) for r in worse}
    for r in bad[:10]:
        known = "" if id(r) in ids else " (expected: docs/benchmark.md, Expected faults)"
        print(f"hic-bench: {r['status']}{known}: {r['arm']}/{r['scenario']}/"
              f"{r['variant'] or '-'}/s{r['seed']}/{r['compensator']}: {r['error_type']}: "
              f"{r['error']}", file=sys.stderr)
    if len(bad) > 10:
        print(f"hic-bench: ... {len(bad) - 10} more not ok ({len(worse)} unexpected in all); "
              f"results.csv has every row", file=sys.stderr)
    return 3 if worse else 0


def main(argv: list[str] | None = None) -> int:
    """``hic-bench``: exit code 0, 2 (bad input), 3 (an unexpected fault), 130 or 1."""
    return guarded_main("hic-bench", run, argv, "interrupted; run the same command again "
                        "to continue")


if __name__ == "__main__":
    sys.exit(main())
