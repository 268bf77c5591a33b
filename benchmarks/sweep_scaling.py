"""Parallel efficiency of hic-sweep: the same sweep on 1 and on N local workers.

    python benchmarks/sweep_scaling.py [SWEEP.yaml] [--workers 2] [--repeats 2]
    python benchmarks/sweep_scaling.py --bench "--arms paper --seeds 4" [--workers 2]

Runs ``hic-sweep`` (as a user would, in a subprocess) alternately with 1 and
with N workers and prints, per run, the wall time, the CPU time of the
sweep's processes and the load average before it; then the speed-up
T1 / TN and the parallel efficiency T1 / (N TN) from the best run of each.
CPU / wall well below the worker count means other processes (or idle
workers) took the difference: read the load column before trusting a figure.

``--bench ARGS`` times ``hic-bench ARGS`` instead (``--no-figures``, a fresh
``--out`` each run), the same way.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_once(sweep: Path, workers: int, out: Path) -> dict:
    load = os.getloadavg()[0]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "hybrid_impedance.cli.sweep", str(sweep),
                           "--workers", str(workers), "--out", str(out), "--force",
                           "--no-progress", "--no-figure"], cwd=ROOT, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 3):
        raise SystemExit(proc.stderr)
    meta = json.loads((out / "meta.json").read_text())
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"workers": workers, "wall_s": wall, "sweep_s": meta["wall_s"], "cpu_s": cpu,
            "load_before": load, "rows": meta["rows"], "rows_ok": meta["rows_ok"]}


def run_bench_once(bench_args: str, workers: int, out: Path) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    load = os.getloadavg()[0]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "hybrid_impedance.cli.bench",
                           *shlex.split(bench_args), "--workers", str(workers), "--out",
                           str(out), "--no-progress", "--no-figures"], cwd=ROOT,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 3):
        raise SystemExit(proc.stderr)
    meta = json.loads((out / "meta.json").read_text())
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"workers": workers, "wall_s": wall, "sweep_s": meta["wall_s"], "cpu_s": cpu,
            "load_before": load, "rows": meta["runs"], "rows_ok": None}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("sweep", nargs="?", default=str(ROOT / "configs" / "sweep_uncertainty.yaml"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--bench", metavar="ARGS",
                    help="time hic-bench ARGS (one quoted string) instead of a sweep")
    args = ap.parse_args()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for w in (1, args.workers):
                if args.bench is not None:
                    r = run_bench_once(args.bench, w, Path(tmp) / f"w{w}")
                else:
                    r = run_once(Path(args.sweep).resolve(), w, Path(tmp) / f"w{w}")
                runs.append(r)
                print(f"workers {w}: {r['wall_s']:6.2f} s wall ({r['sweep_s']:6.2f} s in the "
                      f"sweep), {r['cpu_s']:6.2f} s CPU, CPU/wall {r['cpu_s'] / r['wall_s']:.2f}"
                      f", load before {r['load_before']:.2f}", flush=True)
    t1 = min(r["wall_s"] for r in runs if r["workers"] == 1)
    tn = min(r["wall_s"] for r in runs if r["workers"] == args.workers)
    speedup = t1 / tn
    print(f"best: 1 worker {t1:.2f} s, {args.workers} workers {tn:.2f} s; speed-up "
          f"{speedup:.2f}, parallel efficiency {speedup / args.workers:.2f} "
          f"({os.cpu_count()} cores)")
    if args.json:
        args.json.write_text(json.dumps({"runs": runs, "speedup": speedup,
                                         "efficiency": speedup / args.workers}, indent=2))


if __name__ == "__main__":
    main()
