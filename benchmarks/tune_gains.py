"""Tune each compensator's gains once, on the paper's scenario on the paper's arm, then freeze them.

    python benchmarks/tune_gains.py [--seeds 5] [--workers 2] [--write]

Issue 19's rule: a compensator's gains come from its source, or are tuned once
on the paper's scenario on the paper's arm by this script and then frozen;
never on the other scenarios or arms. For every candidate of a small grid per
compensator (below), this runs the benchmark's own points (``hic-bench``'s
grid: ``configs/paper.yaml``, scenario ``paper``, seeds 0 … N−1 of the model
perturbation) and scores it by the median SSE(f_e) over the seeds; a candidate
with any seed not ``ok`` is out. The winner of each compensator is printed,
with every candidate's score, and with ``--write`` written to
``hybrid_impedance/bench/gains.yaml`` (the file ``hic-bench`` reads), the
table as its comment.

Not tuned: ``none`` (nothing to tune), ``nn`` (the paper's own gains:
η = 0.08, α = 0.8, 10 hidden neurons, its off-line fit), ``time_delay``
(no gain: L is the control period).
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.bench.grid import GAINS_FILE, build_grid, load_gains  # noqa: E402
from hybrid_impedance.bench.runner import run_bench_point  # noqa: E402
from hybrid_impedance.sweep import run_payloads  # noqa: E402

#: Per compensator: its candidates (each a ``compensator`` section): log-spaced around
#: the default of each gain rule (docs/compensators.md), widened until the best is inside
#: the grid or at a bound: an observer's bandwidth at most about half the Nyquist rate of
#: the 1 kHz sampling (π/Δ ≈ 3142 rad/s; measured on this scenario, 3200 rad/s gains
#: 1 % in SSE(f_e) over 1600).
CANDIDATES: dict[str, list[dict]] = {
    "momentum_observer": [{"type": "momentum_observer", "gain": g}
                          for g in (25.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0)],
    "disturbance_observer": [{"type": "disturbance_observer", "bandwidth": w}
                             for w in (25.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0)],
    "adaptive": [{"type": "adaptive", "gamma": g} for g in (0.2, 1.0, 5.0, 20.0)]
    + [{"type": "adaptive", "gamma": g, "friction": True, "gamma_f": gf}
       for g, gf in itertools.product((1.0, 5.0, 10.0, 20.0, 50.0, 100.0), (10.0, 100.0))],
    "rbf": [{"type": "rbf", "rate": r, "phi_max": p}
            for r, p in itertools.product((800.0, 1600.0, 3200.0), (80.0, 320.0, 1280.0))],
}
FIXED = ("none", "nn", "time_delay")


def _label(section: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in section.items() if k != "type") or "defaults"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--write", action="store_true", help="write bench/gains.yaml")
    ap.add_argument("--only", nargs="+", choices=sorted(CANDIDATES), default=sorted(CANDIDATES))
    args = ap.parse_args()

    payloads, owner = [], {}
    for comp in args.only:
        for j, section in enumerate(CANDIDATES[comp]):
            grid = build_grid(["paper"], ["paper"], ["none", comp], args.seeds,
                              gains={comp: section}, validate=(j == 0))
            for p in grid.points:
                pay = grid.payload(p)
                pay["point"] = len(payloads)
                owner[pay["point"]] = (comp, j, p.seed)
                payloads.append(pay)
    scores: dict[tuple[str, int], list] = {}
    t0 = time.perf_counter()

    def done(i: int, rows: list[dict]) -> None:
        comp, j, seed = owner[i]
        row = next(r for r in rows if r["case"] == comp)
        scores.setdefault((comp, j), []).append((seed, row["status"], row.get("sse_fe")))

    run_payloads(payloads, fn=run_bench_point, workers=args.workers, on_point=done,
                 desc="tune", key="hic-tune")
    wall = time.perf_counter() - t0

    gains = load_gains()
    lines = []
    for comp in args.only:
        table = []
        for j, section in enumerate(CANDIDATES[comp]):
            runs = scores.get((comp, j), [])
            ok = len(runs) == args.seeds and all(s == "ok" for _, s, _ in runs)
            med = statistics.median(v for _, _, v in runs) if ok else float("inf")
            table.append((med, j, section, ok, runs))
        best = min(table, key=lambda r: r[0])
        if best[0] == float("inf"):
            raise SystemExit(f"{comp}: no candidate ran every seed to the end")
        gains[comp] = best[2]
        lines.append(f"{comp}: median SSE(f_e) over {args.seeds} seeds")
        for med, j, section, ok, runs in table:
            mark = "  <- frozen" if j == best[1] else ""
            shown = f"{med:.4g}" if ok else "not ok: " + ", ".join(
                f"seed {s} {st}" for s, st, _ in runs if st != "ok")
            lines.append(f"  {_label(section):<42} {shown}{mark}")
    print("\n".join(lines))
    print(f"{len(payloads)} points in {wall:.0f} s on {args.workers} workers")
    if args.write:
        import yaml

        today = datetime.date.today().isoformat()
        head = [
            "# The benchmark's frozen compensator gains: per compensator name, its `compensator`",
            "# section, used unchanged on every arm, scenario, variant and seed of hic-bench.",
            f"# Written by `python benchmarks/tune_gains.py --write` on {today}: each gain",
            "# tuned once on the paper's scenario on the paper's arm (configs/paper.yaml,",
            f"# seeds 0-{args.seeds - 1} of the model perturbation), by the median SSE(f_e); never",
            "# on another scenario or arm. Not tuned: none; nn (the paper's own gains, no seed:",
            "# the benchmark's seed draws its initial weights); time_delay (no gain).",
            "# A compensator not listed here (a plug-in) runs with {type: <name>}.",
            "#",
        ] + [f"# {ln}" for ln in lines]
        order = list(FIXED) + [c for c in gains if c not in FIXED]
        body = yaml.safe_dump({c: gains[c] for c in order}, sort_keys=False)
        tmp = GAINS_FILE.with_suffix(".yaml.tmp")  # a crash mid-write keeps the old file
        tmp.write_text("\n".join(head) + "\n" + body)
        tmp.replace(GAINS_FILE)
        print(f"wrote {GAINS_FILE}")


if __name__ == "__main__":
    main()
