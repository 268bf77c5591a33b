"""Parallel efficiency of hic-sweep: the same sweep on 1 and on N local workers.

    python benchmarks/sweep_scaling.py [SWEEP.yaml] [--workers 2] [--repeats 2]
    python benchmarks/sweep_scaling.py --bench "--arms paper --seeds 4" [--workers 2]
    python benchmarks/sweep_scaling.py ... --ceiling   # and the machine's own ceiling

Runs ``hic-sweep`` (as a user would, in a subprocess) alternately with 1 and
with N workers and prints, per run, the wall time, the CPU time of the
sweep's processes and the load average before it; then the speed-up
T1 / TN and the parallel efficiency T1 / (N TN) from the best run of each.
CPU / wall well below the worker count means other processes (or idle
workers) took the difference: read the load column before trusting a figure.
``--ceiling`` measures, before each pair, what N busy plain processes get of N
cores on this machine (one fixed job alone, then N copies at once): on a
shared or hyper-threaded machine that is below 1, and no executor can beat it.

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


def _timed(argv: list[str], workers: int, out: Path, rows: str) -> dict:
    """Run one command writing ``out``; its wall and CPU time, and its meta.json's counts."""
    load = os.getloadavg()[0]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", *argv], cwd=ROOT, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 3):
        raise SystemExit(proc.stderr)
    meta = json.loads((out / "meta.json").read_text())
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"workers": workers, "wall_s": wall, "sweep_s": meta["wall_s"], "cpu_s": cpu,
            "load_before": load, "rows": meta[rows], "rows_ok": meta.get("rows_ok")}


def run_once(sweep: Path, workers: int, out: Path) -> dict:
    return _timed(["hybrid_impedance.cli.sweep", str(sweep), "--workers", str(workers),
                   "--out", str(out), "--force", "--no-progress", "--no-figure"],
                  workers, out, "rows")


def run_bench_once(bench_args: str, workers: int, out: Path) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    return _timed(["hybrid_impedance.cli.bench", *shlex.split(bench_args), "--workers",
                   str(workers), "--out", str(out), "--no-progress", "--no-figures"],
                  workers, out, "runs")


#: A fixed CPU-bound job (interpreted loop and small matrix products, as a simulation's
#: period), for the machine's own ceiling: N copies at once against one alone.
CEILING_JOB = """
import time, numpy as np
t = time.perf_counter(); s = 0.0
for i in range(8_000_000): s += i * 0.5
a = np.random.default_rng(0).standard_normal((6, 6))
for i in range(300_000): a = 0.5 * (a @ a.T) / (1.0 + np.abs(a).max())
print(time.perf_counter() - t)
"""


def ceiling(workers: int, trials: int = 3) -> dict:
    """The machine's own parallel efficiency: one job alone, then ``workers`` at once.

    No executor, no imports of this package: what N busy processes get of N cores
    here (a shared or hyper-threaded machine gives less than 1). Each is timed
    ``trials`` times, interleaved, and the best of each kept: on a shared host one
    short job alone varied 2.5-4.5 s from one trial to the next (measured), so a
    single pair can read anything from 0.7 to 1.4.
    """
    def run(n: int) -> list[float]:
        procs = [subprocess.Popen([sys.executable, "-c", CEILING_JOB], stdout=subprocess.PIPE,
                                  text=True) for _ in range(n)]
        return [float(p.communicate()[0]) for p in procs]

    alone, together = [], []
    for _ in range(trials):
        alone.append(run(1)[0])
        together.append(run(workers))
    best_alone = min(alone)
    best_together = min(together, key=max)
    return {"alone_s": best_alone, "together_s": best_together, "trials": trials,
            "efficiency": best_alone / max(best_together)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("sweep", nargs="?", default=str(ROOT / "configs" / "sweep_uncertainty.yaml"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--bench", metavar="ARGS",
                    help="time hic-bench ARGS (one quoted string) instead of a sweep")
    ap.add_argument("--ceiling", action="store_true",
                    help="before each pair, measure the machine's own efficiency (N copies "
                         "of a fixed CPU-bound job at once against one alone)")
    args = ap.parse_args()
    runs: list[dict] = []
    ceilings: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            if args.ceiling:
                c = ceiling(args.workers)
                ceilings.append(c["efficiency"])
                print(f"ceiling (best of {c['trials']} trials each): one job alone "
                      f"{c['alone_s']:.2f} s, {args.workers} at once "
                      + ", ".join(f"{t:.2f}" for t in c["together_s"]) + " s: the machine's "
                      f"efficiency {c['efficiency']:.2f}", flush=True)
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
    if ceilings:
        best = max(ceilings)
        print(f"the machine's own efficiency (best of {len(ceilings)}): {best:.2f}; the "
              f"executor's, relative to it: {speedup / args.workers / best:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"runs": runs, "speedup": speedup,
                                         "efficiency": speedup / args.workers,
                                         "ceilings": ceilings}, indent=2))


if __name__ == "__main__":
    main()
