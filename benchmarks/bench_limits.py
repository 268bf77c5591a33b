"""Cost of the per-cycle limit checks (docs/robustness.md quotes its output).

    python benchmarks/bench_limits.py

Times JointLimits.check_state and JointLimits.command on their fast (in-bounds)
path, and the paper's uncompensated run (3000 control cycles) with them.
"""

import sys
import time
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hybrid_impedance.control.compensators import NoCompensator  # noqa: E402
from hybrid_impedance.experiment.run import build_case  # noqa: E402
from hybrid_impedance.schema.config import load_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    sc = build_case(load_config(ROOT / "configs" / "paper.yaml").cases["without_nn"])
    lim = sc.limits
    q, dq, s, tau = sc.q0, np.zeros(sc.robot.n), np.zeros(1), np.array([50.0, 10.0])
    n = 100_000
    for name, fn in (("check_state", lambda: lim.check_state(0.1, q, dq, s)),
                     ("command", lambda: lim.command(0.1, tau))):
        t = min(timeit.repeat(fn, number=n, repeat=5)) / n
        print(f"{name:12s} {t * 1e6:6.2f} µs per call")
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        sc.run(NoCompensator(sc.task.m))
        runs.append(time.perf_counter() - t0)
    cycles = len(sc.reference.t)
    print(f"paper run    {min(runs) * 1e3:6.1f} ms for {cycles} cycles "
          f"({min(runs) / cycles * 1e6:.1f} µs per cycle, best of 5)")


if __name__ == "__main__":
    main()
