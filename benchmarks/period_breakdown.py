"""Where one control period goes on the fast path (the compiled period): each piece alone.

    python benchmarks/period_breakdown.py [--iters 5000] [--dispatch-only]

On the paper's with-NN case (configs/paper.yaml), replaying the states of a
closed-loop run, the median µs of: the Pinocchio calls alone (the floor's
parts), the plant's sensing and its RK4 step, the controller's model terms
and its compiled step, one numba call with no work, and the whole period
(``simulate`` per sample). The pieces run one at a time here, with warm
caches, so their sum is below the loop's figure, where they alternate.

The numba dispatch of a period: every kernel call that Python makes during one
with-NN ``simulate`` is recorded (each kernel of ``hybrid_impedance.kernels``
wrapped for that run), then the same calls, with the same argument objects,
are replayed on kernels that do no work; the replay's time per control period
is what numba's dispatch (typing and unboxing the arguments) costs the loop.
``--dispatch-only`` prints that figure alone (it needs no private member, so
it runs on older checkouts too: copy this file into their benchmarks/).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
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


def _noops(arity: int):
    """A numba function of ``arity`` arguments that does nothing (compiled per signature)."""
    import numba

    names = ", ".join(f"a{i}" for i in range(arity))
    scope: dict = {}
    exec(f"def f({names}):\n    return 0\n", scope)  # noqa: S102 - a fixed template
    return numba.njit(cache=False)(scope["f"])


def dispatch_per_period(sc, nn, repeats: int = 5) -> dict:
    """The numba dispatch of one control period: the loop's kernel calls, replayed on no-ops.

    Returns:
        {"calls": kernel calls per period, "array_args": their array arguments per
        period, "us": median µs per period of the replay, "us_range": [min, max],
        "by_kernel": {name: calls per period}}.
    """
    import numba

    import hybrid_impedance.kernels as kpkg

    calls: list[tuple[str, tuple]] = []
    patched = []
    for info in pkgutil.iter_modules(kpkg.__path__):
        mod = importlib.import_module(f"hybrid_impedance.kernels.{info.name}")
        for name, obj in list(vars(mod).items()):
            if isinstance(obj, numba.core.registry.CPUDispatcher):
                def wrapper(*a, _f=obj, _n=f"{info.name}.{name}"):
                    calls.append((_n, a))
                    return _f(*a)
                patched.append((mod, name, obj))
                setattr(mod, name, wrapper)
    try:
        sc.run(nn)  # warm (compiled, cached)
        calls.clear()
        r = sc.run(nn)
    finally:
        for mod, name, obj in patched:
            setattr(mod, name, obj)
    N = len(r.t)
    noops = {}
    for _, a in calls:
        if len(a) not in noops:
            noops[len(a)] = _noops(len(a))
    replay = [(noops[len(a)], a) for _, a in calls]
    for f, a in replay[:200]:  # compile every signature before timing
        f(*a)
    for f, a in replay:
        f(*a)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for f, a in replay:
            f(*a)
        times.append((time.perf_counter_ns() - t0) / N / 1e3)
    by: dict[str, float] = {}
    for name, _ in calls:
        by[name] = by.get(name, 0.0) + 1.0 / N
    arrays = sum(isinstance(x, np.ndarray) for _, a in calls for x in a)
    return {"calls": len(calls) / N, "array_args": arrays / N, "us": float(np.median(times)),
            "us_range": [float(min(times)), float(max(times))], "by_kernel": by}


def _print_dispatch(d: dict) -> None:
    print(f"{'numba dispatch per period (the calls replayed on no-ops)':<52}{d['us']:>10.2f}"
          f"   range {d['us_range'][0]:.2f}–{d['us_range'][1]:.2f}")
    print(f"  {d['calls']:.2f} kernel calls and {d['array_args']:.1f} array arguments per "
          "period: " + ", ".join(f"{k} {v:.2f}" for k, v in sorted(d["by_kernel"].items())
                                 if v >= 0.01))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=5000)
    ap.add_argument("--dispatch-only", action="store_true",
                    help="only the numba dispatch per period (runs on older checkouts)")
    args = ap.parse_args(argv)
    sc, nn = _paper_with_nn(None)
    if args.dispatch_only:
        _print_dispatch(dispatch_per_period(sc, nn))
        return 0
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
    rec = np.empty(ctrl.record_size)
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
    _print_dispatch(dispatch_per_period(sc, nn))
    return 0


if __name__ == "__main__":
    sys.exit(main())
