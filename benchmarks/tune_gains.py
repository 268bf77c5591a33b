"""Tune the benchmark's compensator gains on held-out seeds, then freeze them.

    python benchmarks/tune_gains.py [--seeds 5] [--workers 2] [--write]

A thin wrapper of :func:`hybrid_impedance.studies.bench.tune.main` (the tuning lives in
the benchmark's package): each tuned compensator's grid runs on the paper's
arm under the ``sensing`` scenario plus a 1-sample measurement delay, on seeds
1000 and above (the benchmark's are below 1000), grows until its optimum is
interior or at a stated bound, and with ``--write`` goes into
``hybrid_impedance/studies/bench/gains.yaml`` with its record (docs/benchmark.md, Gains).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hybrid_impedance.studies.bench.tune import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
