"""Where a benchmark point's time goes, per arm and compensator (issue 26 item 8).

    python benchmarks/bench_points.py [--arms paper ur5_wall panda_wall] [--scenario paper]
                                      [--seed 1] [--repeats 3] [--json FILE]

For each arm, one point of ``hic-bench``'s default grid (the scenario's first variant,
seed ``--seed``, 3 s runs, the fair rehearsal) is run the way a worker runs it
(:func:`~hybrid_impedance.studies.bench.runner.run_bench_point`: one parse, one scenario per
uncompensated run, one shared rehearsal), after a warm-up point, ``--repeats`` times.
Printed per compensator, the median over the repeats of:

* ``cpu_s``: the process's CPU time for the case (``time.process_time``: what a quiet
  core would take; less sensitive to the machine's load than wall time),
* ``wall_s``: its wall time, and ``loop_s``: the closed-loop simulation's alone,
* ``setup_s`` = wall_s − loop_s: building, the rehearsal run (the first case that needs
  it pays for it), the off-line fit, the metrics;
* ``path``: ``compiled`` when the run took the loop's fused compiled path, ``python``
  otherwise (the compensator has no built-in compiled form, or its options need Python).

And per point: the parse, the whole point's CPU and wall time. The load
(``os.getloadavg``) is printed beside the figures: timings taken while the machine
is shared are upper bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

# As hic-bench's workers run (sweep.execute._single_threaded_blas): one BLAS thread, so a
# threaded OpenBLAS's spinning does not count as the fit's CPU time.
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.experiment.build import build_case  # noqa: E402
from hybrid_impedance.experiment.run import run_case  # noqa: E402
from hybrid_impedance.schema.config import parse_config  # noqa: E402
from hybrid_impedance.studies.bench.grid import build_grid  # noqa: E402
from hybrid_impedance.studies.bench.runner import _warm_up  # noqa: E402


def _path(run) -> str:
    """``compiled`` when the case's controller took the fused compiled loop."""
    if run is None:
        return "?"
    controller = run.built.controller(_compensator(run))
    return "compiled" if controller.compiled() is not None else "python"


def _compensator(run):
    from hybrid_impedance.experiment.run import build_compensator

    return build_compensator(run.config.compensator, run.built.task.m, run.config.seed,
                             lambda: None)


def time_point(payload: dict, share: bool = True) -> dict:
    """One point run as a worker runs it; per case cpu_s, wall_s, loop_s, path.

    ``share``: one scenario per uncompensated run (today's worker); False builds each
    case's scenario afresh (the worker before it shared them).
    """
    c0, w0 = time.process_time(), time.perf_counter()
    cfg = parse_config(payload["config"], payload["base_dir"], name=payload["name"])
    parse_s = time.perf_counter() - w0
    cache: dict = {}
    built_cases: dict = {}
    cases = {}
    for name in payload["cases"]:
        case = cfg.cases[name]
        c, w = time.process_time(), time.perf_counter()
        key = case.uncompensated_key() if share else name
        if key not in built_cases:
            built_cases[key] = build_case(case)
        run = run_case(case, cache=cache, built=built_cases[key])
        cpu, wall = time.process_time() - c, time.perf_counter() - w
        loop = run.loop_s if run.loop_s is not None else 0.0
        cases[name] = {"cpu_s": cpu, "wall_s": wall, "loop_s": loop, "setup_s": wall - loop,
                       "path": _path(run), "status": "ok" if run.result.fault is None
                       else run.result.fault.kind}
    return {"parse_s": parse_s, "cpu_s": time.process_time() - c0,
            "wall_s": time.perf_counter() - w0, "cases": cases}


def main() -> None:
    """Time one point per arm; print the table and optionally write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--arms", nargs="+", default=["paper", "ur5_wall", "panda_wall"])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rehearsal", default="fair",
                    help="fair (the default grid's) or paper; 'none' for a checkout whose "
                         "build_grid has no rehearsal argument (its own default)")
    ap.add_argument("--no-share", action="store_true",
                    help="build every case's scenario afresh (the worker before 2026-12-24)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    out: dict = {"load_before": os.getloadavg(), "scenario": args.scenario,
                 "rehearsal": args.rehearsal, "share": not args.no_share, "arms": {}}
    for arm in args.arms:
        extra = {} if args.rehearsal == "none" else {"rehearsal": args.rehearsal}
        grid = build_grid([arm], [args.scenario], seeds=args.seed + 1, validate=False, **extra)
        pts = [p for p in grid.points if p.variant == grid.points[0].variant]
        warm, point = grid.payload(pts[0]), grid.payload(pts[args.seed])
        _warm_up(warm)
        time_point(warm, not args.no_share)
        reps = [time_point(point, not args.no_share) for _ in range(args.repeats)]
        med = {k: statistics.median(r[k] for r in reps) for k in ("parse_s", "cpu_s", "wall_s")}
        cases = {c: {k: statistics.median(r["cases"][c][k] for r in reps)
                     for k in ("cpu_s", "wall_s", "loop_s", "setup_s")}
                 | {"path": reps[0]["cases"][c]["path"], "status": reps[0]["cases"][c]["status"]}
                 for c in point["cases"]}
        out["arms"][arm] = {**med, "cases": cases, "point": pts[args.seed].key}
        print(f"{arm} ({pts[args.seed].key}): point cpu {med['cpu_s']:.2f} s, wall "
              f"{med['wall_s']:.2f} s (parse {med['parse_s']:.3f} s); load "
              f"{os.getloadavg()[0]:.2f}")
        print(f"  {'compensator':<22}{'cpu_s':>8}{'wall_s':>8}{'loop_s':>8}{'setup_s':>8}  path")
        for c, v in cases.items():
            print(f"  {c:<22}{v['cpu_s']:8.3f}{v['wall_s']:8.3f}{v['loop_s']:8.3f}"
                  f"{v['setup_s']:8.3f}  {v['path']} {v['status']}")
    out["load_after"] = os.getloadavg()
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
