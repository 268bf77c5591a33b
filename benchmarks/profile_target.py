"""The paper's with-NN closed loop, run N times: a target for a profiler.

    py-spy record -r 1000 --native --format raw -o prof.txt -- \\
        python benchmarks/profile_target.py 3
    python benchmarks/spy_summary.py prof.txt

The set-up (scenario, off-line training) happens before the marked loop;
spy_summary.py keeps only the samples inside ``closed_loop``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.control.compensators import NoCompensator  # noqa: E402
from hybrid_impedance.experiment.run import build_case, make_compensator  # noqa: E402
from hybrid_impedance.schema.config import parse_config  # noqa: E402


def closed_loop(sc, nn, repeats: int) -> float:
    t0 = time.perf_counter()
    for _ in range(repeats):
        sc.run(nn)
    return time.perf_counter() - t0


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    paper = ROOT / "configs" / "paper.yaml"
    cfg = parse_config(yaml.safe_load(paper.read_text()), paper.parent)
    cc = cfg.cases["with_nn"]
    sc = build_case(cc)
    nn, _, _ = make_compensator(cc.compensator, sc.task.m,
                                lambda: sc.run(NoCompensator(sc.task.m)), cc.seed)
    wall = closed_loop(sc, nn, repeats)
    sim = repeats * len(sc.reference.t) * sc.dt
    print(f"{repeats} with_nn runs: {sim:g} s simulated in {wall:.2f} s "
          f"({sim / wall:.1f}× realtime)")


if __name__ == "__main__":
    main()
