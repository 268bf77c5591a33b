"""Where one control period of the compiled loop goes: each piece timed alone.

    python benchmarks/period_breakdown.py [--iters 5000]

On the paper's with-NN case (configs/paper.yaml), replaying the states of a
closed-loop run, the median µs of: the Pinocchio calls alone (the floor's
parts), the plant's sensing and its RK4 step, the controller's model terms
and its compiled step, one numba call with no work, and the whole period
(``simulate`` per sample). The pieces run one at a time here, with warm
caches, so their sum is below the loop's figure, where they alternate.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from bench import _paper_with_nn  # noqa: E402

from hybrid_impedance.kernels import kernel  # noqa: E402

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@kernel
def _noop(a, b, c, d, e):  # pragma: no cover - compiled
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=5000)
    args = ap.parse_args(argv)
    sc, nn = _paper_with_nn(None)
    log = sc.run(nn)
    plant, robot = sc.plant, sc.plant.robot
    model, data, fid = robot.model, robot.data, robot.tool_id
    ctrl = sc.controller(nn)
    est = ctrl.model
    k = 1500
    q, dq, tau = log.q[k].copy(), log.dq[k].copy(), log.tau[k].copy()
    ref = np.concatenate([sc.reference.p[k], sc.reference.v[k], sc.reference.a[k],
                          sc.reference.f_d[k]])
    R, w_e = sc.reference.R[k], np.zeros(6)
    rec = np.empty(ctrl._width)
    ctrl.reset(est.state(log.q[0], log.dq[0]))
    st = est.state(q, dq, copy=False)
    A = np.zeros(3)

    def timed(f) -> float:
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter_ns()
            for _ in range(args.iters):
                f()
            best = min(best, (time.perf_counter_ns() - t0) / args.iters / 1e3)
        return best

    def plant_period():
        plant.sense()
        plant.advance(tau, sc.dt)

    rows = [
        ("Pinocchio: computeFrameJacobian", lambda: pin.computeFrameJacobian(
            model, data, q, fid, LWA)),
        ("Pinocchio: aba", lambda: pin.aba(model, data, q, dq, tau)),
        ("Pinocchio: the controller's 4 calls", lambda: (
            pin.computeAllTerms(model, data, q, dq), pin.updateFramePlacement(model, data, fid),
            pin.getFrameJacobian(model, data, fid, LWA),
            pin.getFrameClassicalAcceleration(model, data, fid, LWA))),
        ("a numba call of 5 arrays, no work", lambda: _noop(A, A, A, A, A)),
        ("plant.sense()", plant.sense),
        ("plant.sense() + plant.advance(): RK4, 4 stages", plant_period),
        ("controller: model.state(copy=False)", lambda: est.state(q, dq, copy=False)),
        ("controller: step_into (one fused kernel)", lambda: ctrl.step_into(rec, st, ref, R,
                                                                            w_e)),
    ]
    plant.reset(q, dq)
    print(f"{'piece':<52}{'median µs':>10}")
    for name, f in rows:
        print(f"{name:<52}{timed(f):>10.2f}")
    t0 = time.perf_counter()
    r = sc.run(nn)
    print(f"{'the whole period in simulate (one with-NN run)':<52}"
          f"{(time.perf_counter() - t0) / len(r.t) * 1e6:>10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
