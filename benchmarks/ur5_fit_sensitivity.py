"""How much the UR5 with-NN case moves when its off-line training targets move by 1 ulp.

    python benchmarks/ur5_fit_sensitivity.py

Runs configs/ur5_wall.yaml's with_nn case three times, with the targets of
the network's off-line fit multiplied by 1, 1 + 1e-15 and 1 − 1e-15, and
prints the SSEs and the contact events of each: the spread a change of
rounding anywhere before the fit can cause (docs/performance.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.control import compensators  # noqa: E402
from hybrid_impedance.experiment.run import run_case  # noqa: E402
from hybrid_impedance.schema.config import load_config  # noqa: E402


def main() -> int:
    fit = compensators.NeuralCompensator.fit
    case = load_config(ROOT / "configs" / "ur5_wall.yaml").cases["with_nn"]
    for scale in (1.0, 1.0 + 1e-15, 1.0 - 1e-15):
        def scaled(self, X, target, epochs, rng, scale=scale):
            return fit(self, X, target * scale, epochs, rng)

        compensators.NeuralCompensator.fit = scaled  # type: ignore[method-assign]
        try:
            r = run_case(case)
        finally:
            compensators.NeuralCompensator.fit = fit  # type: ignore[method-assign]
        m = r.metrics
        print(f"targets × {scale!r:<20} SSE(pos) {m['sse_pos']:.4e}  SSE(vel) {m['sse_vel']:.4e}"
              f"  SSE(f_e) {m['sse_fe']:.4e}  events {[(e.t, e.kind) for e in r.result.events]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
