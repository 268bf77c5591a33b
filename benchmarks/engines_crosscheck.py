"""The figures and numbers of docs/engines.md: both engines on the paper's task, and friction.

    python benchmarks/engines_crosscheck.py [--out docs/figures]

Runs configs/paper_mujoco.yaml on MuJoCo and on our Pinocchio plant (the
same Kelvin–Voigt wall), and configs/paper_friction.yaml (μ = 0.3) on
MuJoCo; prints the cross-check numbers and writes engines_forces.png and
friction_forces.png.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.experiment.run import run_case  # noqa: E402
from hybrid_impedance.schema.config import parse_config  # noqa: E402

CONFIGS = ROOT / "configs"


def runs(path: Path, engine: str | None = None) -> dict:
    raw = yaml.safe_load(path.read_text())
    raw.pop("compare", None)
    if engine is not None:
        raw = copy.deepcopy(raw)
        raw["plant"]["engine"] = engine
    cfg = parse_config(raw, path.parent, name=path.stem)
    cache: dict = {}
    return {name: run_case(c, cache=cache) for name, c in cfg.cases.items()}


def contact_events(result) -> list:
    return [(e.kind, round(e.t, 4)) for e in result.events if e.kind.startswith("contact")]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    args = ap.parse_args()
    path = CONFIGS / "paper_mujoco.yaml"
    ours, mj = runs(path, "pinocchio"), runs(path)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, case in zip(axes, ("without_nn", "with_nn")):
        a, b = ours[case].result, mj[case].result
        print(f"{case}: max |q_pin - q_mj| = {np.abs(a.q - b.q).max():.3g} rad, "
              f"max |f_pin - f_mj| = {np.abs(a.f_contact - b.f_contact).max():.3g} N, "
              f"same contact events: {contact_events(a) == contact_events(b)} "
              f"{contact_events(a)[:4]}")
        for name in ("sse_pos", "sse_vel", "sse_fe"):
            print(f"    {name}: pinocchio {ours[case].metrics[name]:.4g}, "
                  f"mujoco {mj[case].metrics[name]:.4g}")
        ax.plot(a.t, a.f_d[:, 0], "k:", lw=1, label="f_d")
        ax.plot(a.t, a.f_contact, lw=2.5, alpha=0.6, label="ours (Pinocchio, RK4 1 ms)")
        ax.plot(b.t, b.f_contact, "--", lw=1.2, label="MuJoCo (RK4, 4 × 0.25 ms)")
        ax.set_ylabel("normal force, N")
        ax.set_title(f"{case}: Kelvin–Voigt wall K = 1e4 N/m, B = 100 N·s/m; "
                     f"max difference {np.abs(a.f_contact - b.f_contact).max():.2g} N",
                     fontsize=9)
        ax.legend(fontsize=8, loc="upper left")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t, s")
    fig.tight_layout()
    fig.savefig(args.out / "engines_forces.png", dpi=110)

    fr = runs(CONFIGS / "paper_friction.yaml")
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for col, case in enumerate(("without_nn", "with_nn")):
        r0, r1 = mj[case].result, fr[case].result
        m0, m1 = mj[case].metrics, fr[case].metrics
        n_events = len(contact_events(r1))
        print(f"{case}: mu=0 sse_pos {m0['sse_pos']:.3g} sse_fe {m0['sse_fe']:.4g}; "
              f"mu=0.3 sse_pos {m1['sse_pos']:.3g} sse_fe {m1['sse_fe']:.4g}, "
              f"{n_events} contact events, in contact {np.mean(r1.f_contact > 0):.3f} of the run")
        ax = axes[0, col]
        ax.plot(r0.t, r0.f_d[:, 0], "k:", lw=1, label="f_d")
        ax.plot(r0.t, r0.f_e[:, 0], lw=1.5, label="normal, μ = 0")
        ax.plot(r1.t, r1.f_e[:, 0], lw=1, label="normal, μ = 0.3")
        ax.plot(r1.t, r1.f_e[:, 1], lw=1, label="tangential (friction), μ = 0.3")
        ax.set_title(f"{case}: f_e on the wall (MuJoCo)", fontsize=9)
        ax.set_ylabel("N")
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
        ax = axes[1, col]
        ax.semilogy(r0.t, np.abs(r0.e[:, 1]) + 1e-12, lw=1.5, label="|e| along the wall, μ = 0")
        ax.semilogy(r1.t, np.abs(r1.e[:, 1]) + 1e-12, lw=1, label="|e| along the wall, μ = 0.3")
        ax.set_ylabel("m")
        ax.set_xlabel("t, s")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out / "friction_forces.png", dpi=110)
    print(f"wrote {args.out / 'engines_forces.png'} and {args.out / 'friction_forces.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
