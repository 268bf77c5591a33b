"""Cost of the passivity layers per control period (docs/passivity.md quotes its output).

    python benchmarks/bench_passivity.py [--period-only]

The compiled period (issue 28's target: both layers on ≤ 5 µs per period beyond
without them): a shipped config's ``without_nn`` case run whole (``simulate``, the
compiled period) with both layers off and with the tank and the guard on, the two
interleaved run by run, each run followed by the floor of its own periods
(benchmarks/bench.py's ``loop_floor``); printed: µs per period of each, their
difference (the median of the per-repetition differences) and each one's ratio to
the floor.

Three numbers per task size (m axes, n joints; the guard's default 64-sample
window and 40–500 Hz band at 1 kHz, 30 bins): the layers' kernels alone, called in a
compiled loop (what a fused compiled step would pay: no Python call overhead);
the same kernels called one by one from Python; and
``PassivityLayers.apply``, the Python path's hook as the controller calls it.
"""

import sys
import timeit
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hybrid_impedance.control.passivity import (  # noqa: E402
    EnergyTank,
    OscillationGuard,
    PassivityLayers,
)
from hybrid_impedance.kernels import passivity as kp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

DT = 1e-3


@numba.njit(cache=False)
def _compiled_loop(samples, fe_series, T, tp, gp, force, Md, Bd, Kd, dx, de, e, f_d, phi, dq,
                   tau_c, ring, D, tw, weight, scale, per_bin, gstate, tout, xdd, fe, rows):
    head = 0
    a = np.empty(rows.size)
    for k in range(samples):
        for j in range(rows.size):
            a[j] = fe_series[k % fe_series.shape[0], rows[j]]
        head = kp.sdft_update(ring, head, a, D, tw)
        P, b = kp.band_power(D, weight, scale, per_bin)
        kp.guard_step(P, gp, gstate)
        alpha = kp.tank_step(T, tp, force, Md, Bd, Kd, dx, de, e, f_d, phi, dq, tau_c,
                             gstate[2], gstate[3], gstate[2], tout)
        T = tout[1] if tout[1] > 0.05 else 0.2
        kp.apply_layers(force, Md, Bd, dx, fe, f_d, alpha, gstate[2], gstate[3], xdd, phi,
                        tau_c)
    return T


def _measure(m: int, n: int, nf: int, rng: np.random.Generator) -> None:
    """Time the layers on m task axes (nf force rows) and n joints; print one line."""
    force = np.r_[np.zeros(m - nf), np.ones(nf)]
    Md, Bd, Kd = np.full(m, 2.5), np.full(m, 50.0), np.full(m, 250.0)
    layers = PassivityLayers(EnergyTank(bound=0.2), OscillationGuard(threshold=1.0),
                             force.astype(bool), Md, Bd,
                             Kd, DT)
    v = [rng.normal(0, 0.01, m) for _ in range(5)]
    dx, de, e, f_d, phi = v
    fe = 10 + rng.normal(0, 1, m)
    dq, tau_c = rng.normal(0, 0.1, n), rng.normal(0, 1, n)
    fe_series = 10 + rng.normal(0, 1, (1000, m))
    xdd = np.zeros(m)
    args = (layers._tp, layers._gp, force, Md, Bd, Kd, dx, de, e, f_d, phi,
            dq, tau_c, layers._ring, layers._D, layers._twiddle, layers._weight,
            layers._scale, layers._per_bin, layers._gstate, np.zeros(4), xdd, fe,
            np.flatnonzero(force))
    _compiled_loop(10, fe_series, 0.2, *args)
    N = 200_000
    t = min(timeit.repeat(lambda: _compiled_loop(N, fe_series, 0.2, *args), number=1,
                          repeat=5)) / N
    per = 20_000
    t_py = min(timeit.repeat(lambda: layers.apply(xdd, phi, tau_c, dx, de, e, fe, f_d, dq),
                             number=per, repeat=5)) / per
    print(f"m={m} n={n} force rows {nf}, {layers.k1 - layers.k0 + 1} bins: kernels in a "
          f"compiled loop {t * 1e6:5.2f} µs/period; PassivityLayers.apply (Python path) "
          f"{t_py * 1e6:5.2f} µs/period")


def compiled_period(config: str, duration: float, repeats: int) -> dict:
    """µs per compiled period of ``config``'s without_nn case, layers off and both on."""
    import time

    import yaml
    from bench import loop_floor  # benchmarks/bench.py (this script's directory)

    from hybrid_impedance.control.compensators import NoCompensator
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.schema.config import merge, parse_config

    path = ROOT / "configs" / f"{config}.yaml"
    raw = yaml.safe_load(path.read_text())
    raw["simulation"]["duration"] = duration
    both = {"controller": {"passivity": {"type": "energy_tank"},
                           "guard": {"type": "oscillation"}}}
    scs = {}
    for label, over in (("off", {}), ("both", both)):
        cases = parse_config(merge(raw, over), path.parent).cases
        case = cases["without_nn"] if "without_nn" in cases else next(iter(cases.values()))
        sc = build_case(case)
        ctl = sc.controller(NoCompensator(sc.task.m))
        if ctl.compiled() is None:
            raise SystemExit(f"{config} {label}: the controller offers no compiled pieces")
        scs[label] = sc
        sc.run(NoCompensator(sc.task.m))  # warm-up: kernels loaded
    per, ratio = {"off": [], "both": []}, {"off": [], "both": []}
    for _ in range(repeats):
        for label, sc in scs.items():
            t0 = time.perf_counter()
            res = sc.run(NoCompensator(sc.task.m))
            t = time.perf_counter() - t0
            per[label].append(t / len(res.t) * 1e6)
            ratio[label].append(t / loop_floor(sc.plant.robot, res))
    diff = np.array(per["both"]) - np.array(per["off"])
    out = {k: float(np.median(v)) for k, v in per.items()}
    print(f"{config} ({len(res.t)} periods, {repeats} interleaved repetitions): compiled "
          f"period off {out['off']:6.2f} µs (×{np.median(ratio['off']):.2f} floor), both "
          f"layers {out['both']:6.2f} µs (×{np.median(ratio['both']):.2f} floor); "
          f"difference median {np.median(diff):+.2f} µs [{diff.min():+.2f}, {diff.max():+.2f}]")
    return {"off_us": out["off"], "both_us": out["both"], "diff_us": float(np.median(diff))}


def main() -> None:
    if "--period-only" not in sys.argv:
        rng = np.random.default_rng(0)
        for m, n, nf in ((2, 2, 1), (6, 7, 3)):
            _measure(m, n, nf, rng)
    for config in ("paper", "panda_wall"):
        compiled_period(config, 2.0, 9)


if __name__ == "__main__":
    main()
