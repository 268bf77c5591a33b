"""The long noisy run of issue 13 (docs/beyond.md): the paper's task back and forth
for 30 s under real sensing, the network's weights and errors under the paper's
rule and a bounded one.

    python benchmarks/long_noisy_run.py --figure docs/figures/long_noisy_run.png

The tool slides up the wall from p1 to p2 in 3 s (the paper's cycloid), back
down in 3 s, and so on; the desired force rises to 10 N in the first 3 s and
stays. The sensors are those of one point of configs/sweep_sensing.yaml
(--counts, --ft-noise, --estimator). The network's initial weights are the
paper's: trained off-line on the uncompensated run of the paper's 3-s task with
the same sensors. Both rules start from them; the bounded rule is the
projection of the weights onto a ball of radius R (--radius, one run per
value) around them. --json caches the runs (a rerun only computes new ones).
Prints per-cycle RMS force and position errors and the weight deviation.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class BackAndForth:
    """Cycloidal back and forth between the start pose and ``end`` (orientation held).

    Attributes:
        end: (3,) far end of the path, world, m.
        half_period: time of one way, s.
    """

    end: tuple
    half_period: float

    def sample(self, t, p_start, R_start):
        N = len(t)
        d = np.asarray(self.end, float) - p_start
        Th = self.half_period
        seg = np.floor(t / Th + 1e-12)
        tau = t / Th - seg
        w = 2 * np.pi
        s = tau - np.sin(w * tau) / w
        ds = (1 - np.cos(w * tau)) / Th
        dds = w * np.sin(w * tau) / Th**2
        up = (seg % 2) == 0
        sign = np.where(up, 1.0, -1.0)
        frac = np.where(up, s, 1.0 - s)
        p = p_start + frac[:, None] * d
        v = np.zeros((N, 6))
        a = np.zeros((N, 6))
        v[:, :3] = (sign * ds)[:, None] * d
        a[:, :3] = (sign * dds)[:, None] * d
        return p, np.tile(R_start, (N, 1, 1)), v, a


def _experiments(args):
    """(the paper's with-NN scenario, the long back-and-forth one) with the noisy sensors."""
    import yaml

    import hybrid_impedance as hi
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.schema.config import parse_config

    raw = yaml.safe_load((ROOT / "configs" / "paper.yaml").read_text())
    raw["seed"] = args.seed
    raw["sensors"] = {"encoder": {"counts_per_rev": args.counts, "velocity": "finite_difference"},
                      "force": {"noise": args.ft_noise},
                      "acceleration": {"estimator": args.estimator}}
    case = parse_config(raw, ROOT / "configs").cases["with_nn"]
    paper = build_case(case)
    mc = case.task.motion
    long = build_case(case.model_copy(update={
        "name": "long_noisy_run",
        "task": case.task.model_copy(update={
            "motion": BackAndForth(tuple(mc.end.position), mc.duration),
            "force": hi.Ramp(10.0, duration=3.0)}),
        "simulation": case.simulation.model_copy(update={"duration": args.duration})}))
    return paper, long


def _run(job):
    """One rule's long run: (rule name, t, ‖θ − θ₀‖, errors)."""
    args, label = job
    rule, _, radius = label.partition(" R=")
    import hybrid_impedance as hi
    from hybrid_impedance.control.compensators import LearningRule, NeuralCompensator, NoCompensator
    from hybrid_impedance.experiment.run import make_compensator

    paper, long = _experiments(args)
    learning = LearningRule() if rule == "backprop" else LearningRule("projection",
                                                                      radius=float(radius))
    spec = hi.NeuralNetwork(hidden=10, eta=0.08, alpha=0.8, init="offline", epochs=20, seed=0,
                            learning=learning)
    nn0, w0, _ = make_compensator(spec, 2, lambda: paper.run(NoCompensator(2)))

    class Recording(NeuralCompensator):
        def reset(self, x_t0):
            super().reset(x_t0)
            self.dev, self.norm = [], []

        def update(self, eps):
            super().update(eps)
            self.dev.append(self.weight_deviation())
            self.norm.append(self.weight_norm())

        def compiled(self, ctx):
            return None  # records at every update: the Python path

    nn = Recording(w0, spec.eta, spec.alpha, learning)
    r = long.run(nn)
    return {"rule": label, "t": r.t.tolist(), "dev": nn.dev, "norm": nn.norm,
            "fe_err": (r.f_d[:, 0] - r.f_e[:, 0]).tolist(), "e_x": r.e[:, 1].tolist(),
            "completed": bool(r.completed), "metrics": long.metrics(r),
            "norm0": float(np.sqrt(sum(np.sum(a**2) for a in (w0.W1, w0.B1, w0.W2, w0.B2))))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--counts", type=int, default=2**18)
    p.add_argument("--ft-noise", type=float, default=0.1)
    p.add_argument("--estimator", default="finite_difference")
    p.add_argument("--seed", type=int, default=0,
                   help="the case's seed: the F/T noise realisation (docs/beyond.md)")
    p.add_argument("--radius", type=float, nargs="+", default=[5.0],
                   help="radii of the projection runs")
    p.add_argument("--figure")
    p.add_argument("--json", help="write the runs here (and reuse the ones already in it)")
    args = p.parse_args()
    labels = ["backprop"] + [f"projection R={r:g}" for r in args.radius]
    done = {}
    if args.json and Path(args.json).is_file():
        done = {o["rule"]: o for o in json.loads(Path(args.json).read_text())}
    todo = [lb for lb in labels if lb not in done]
    with ProcessPoolExecutor(min(2, max(1, len(todo)))) as ex:
        done.update({o["rule"]: o for o in ex.map(_run, [(args, lb) for lb in todo])})
    out = [done[lb] for lb in labels]
    if args.json:
        Path(args.json).write_text(json.dumps(list(done.values())))
    cycle = 6.0
    print(f"sensors: encoder {args.counts} counts/rev (finite-difference velocity), F/T σ "
          f"{args.ft_noise} N, estimator {args.estimator}, seed {args.seed}")
    print("| rule | cycle | RMS(f_d − f_e), N | RMS(e_x), m | max ‖θ − θ₀‖ in cycle | "
          "‖θ‖ at end of cycle |")
    print("|---|---:|---:|---:|---:|---:|")
    for o in out:
        t, fe, ex = np.array(o["t"]), np.array(o["fe_err"]), np.array(o["e_x"])
        dev, norm = np.array(o["dev"]), np.array(o["norm"])
        for c in range(int(np.ceil(t[-1] / cycle))):
            sel = (t >= c * cycle) & (t < (c + 1) * cycle)
            ks = np.flatnonzero(sel)
            ks_u = ks[ks < len(dev)]
            print(f"| {o['rule']} | {c + 1} | {np.sqrt(np.mean(fe[sel]**2)):.3g} | "
                  f"{np.sqrt(np.mean(ex[sel]**2)):.3g} | {dev[ks_u].max():.3g} | "
                  f"{norm[ks_u[-1]]:.4g} |")
        m = o["metrics"]
        print(f"{o['rule']}: completed {o['completed']}, SSE(f_e) {m['sse_fe']:.4g} N², "
              f"SSE(pos) {m['sse_pos']:.4g} m², ‖θ₀‖ {o['norm0']:.4g}", file=sys.stderr)
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
        for o in out:
            t = np.array(o["t"])
            ax[0].plot(t[1:len(o["dev"]) + 1], o["dev"], label=o["rule"])
            w = int(0.5 / (t[1] - t[0]))  # 0.5-s moving RMS
            k = np.ones(w) / w
            ax[1].plot(t, np.sqrt(np.convolve(np.array(o["fe_err"])**2, k, "same")),
                       label=o["rule"])
            ax[2].plot(t, np.sqrt(np.convolve(np.array(o["e_x"])**2, k, "same")),
                       label=o["rule"])
        for r in args.radius:
            ax[0].axhline(r, color="k", ls="--", lw=0.8)
        ax[0].set_ylabel("‖θ − θ₀‖")
        ax[1].set_ylabel("RMS f_d − f_e, N")
        ax[2].set_ylabel("RMS e_x, m")
        ax[1].set_yscale("log")
        ax[2].set_yscale("log")
        ax[2].set_xlabel("t, s")
        for a in ax:
            a.grid(True, alpha=0.3)
        ax[0].legend(fontsize=8)
        fig.suptitle(f"{args.duration:g} s back and forth, encoder {args.counts} counts/rev, "
                     f"F/T σ {args.ft_noise} N, ε by {args.estimator}")
        fig.tight_layout()
        fig.savefig(args.figure, dpi=110)


if __name__ == "__main__":
    main()
