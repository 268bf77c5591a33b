"""The stability map: measured points of a sweep against the predicted boundary.

    python -m hybrid_impedance.cli.stability_map runs/sweep_stability [--out FIG.png]

Reads the folder ``hic-sweep configs/sweep_stability.yaml`` wrote, classifies
every row (:func:`classify`), computes the predicted margin of each point's
uncompensated case (:func:`hybrid_impedance.studies.stability.case_stability`),
prints a Markdown table of both with their agreement, and draws the predicted
boundary (margin = 0 over wall stiffness × B_d / B_critical, one panel per
model-error factor) over the measured points.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from .margin import MillsLockhorstContact, stability_margin

#: Growth of the contact force's oscillation (metric ``fe_osc_growth``) above
#: which a run counts as unstable: a root at |z| = 1.0015 over the 150 samples
#: of a 0.6 s run's last quarter grows the oscillation e^{0.0015·150} ≈ 1.25×.
MAX_GROWTH = 1.25


def classify(row: dict) -> bool:
    """Whether a sweep row's run was stable.

    Stable: the run reached its end without a fault, the tool kept contact
    over the last quarter of the run (f_e > 0) and the oscillation of f_e did
    not grow over it (``fe_osc_growth`` ≤ :data:`MAX_GROWTH`): a bounded,
    settling force error.
    """
    if row.get("status") != "ok":
        return False
    try:
        lo, growth = float(row["fe_tail_min"]), float(row["fe_osc_growth"])
    except (KeyError, TypeError, ValueError):
        return False
    return lo > 0 and growth <= MAX_GROWTH


def b_critical(Md: float, Ke1: float) -> float:
    """2 √(M_d K_e1), N·s/m.

    The damping that makes eq 10 closed through the wall's static stiffness
    critically damped.
    """
    return 2.0 * np.sqrt(Md * Ke1)


def read_map_folder(folder: Path) -> tuple[Any, list[dict], dict]:
    """(the sweep, its results.csv rows, each point's linearised axes) of a sweep's folder."""
    from ...schema.config import parse_config
    from .stability import case_axes
    from .sweep import load_sweep

    sweep = load_sweep(folder / "sweep.yaml")
    with open(folder / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    axes = {}
    for i in range(len(sweep.points)):
        cfg = parse_config(sweep.point_config(i), sweep.config_path.parent)
        case = cfg.cases[sweep.cases[0]]
        axes[i] = case_axes(case)
    return sweep, rows, axes


def map_records(rows: list[dict], axes: dict) -> list[dict]:
    """One record per row: its point's wall, B_d / B_crit, κ, predicted margin, measured."""
    recs = []
    for r in rows:
        i = int(r["point"])
        force, imp = axes[i]
        w = force.wall
        pred = stability_margin(force, imp)
        recs.append(dict(point=i, case=r["case"], Ke=w.Ke1, ratio=force.Bd / b_critical(
            force.Md, w.Ke1), scale=float(r["model_scale"]), kappa=force.kappa,
            margin=pred.margin, measured=classify(r), status=r["status"]))
    return recs


def map_table(recs: list[dict], cases: list[str]) -> list[str]:
    """The Markdown table of :func:`map_records` and one agreement line per case."""
    out = ["| Ke N/m | B_d/B_crit | model scale | κ | predicted margin | without NN | with NN |",
           "|---:|---:|---:|---:|---:|---|---|"]
    by_point: dict[int, dict] = {}
    for rec in recs:
        by_point.setdefault(rec["point"], {})[rec["case"]] = rec
    agree = {c: [0, 0] for c in cases}
    for _i, point in sorted(by_point.items()):
        r0 = next(iter(point.values()))
        cells = []
        for c in cases:
            got = point.get(c)
            if got is None:
                cells.append("–")
                continue
            ok = got["measured"] == (got["margin"] > 0)
            agree[c][0] += ok
            agree[c][1] += 1
            cells.append(("stable" if got["measured"] else "UNSTABLE") + ("" if ok else " ≠"))
        out.append(f"| {r0['Ke']:g} | {r0['ratio']:.3g} | {r0['scale']:g} | {r0['kappa']:.3f} | "
                   f"{r0['margin']:+.4f} | " + " | ".join(cells) + " |")
    out += [f"{c}: the prediction's sign agrees with the run at {n_ok} of {n} points"
            for c, (n_ok, n) in agree.items()]
    return out


def draw_map(recs: list[dict], axes: dict, cases: list[str], out: Path) -> None:
    """Draw the predicted boundary over the measured points (:func:`map_records`) to out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scales = sorted({r["scale"] for r in recs})
    fig, axs = plt.subplots(1, len(scales), figsize=(5.5 * len(scales), 4.6), squeeze=False)
    Ke = np.logspace(3, 6, 61)
    ratio = np.logspace(-2, 2, 81)
    markers = {c: m for c, m in zip(cases, ["o", "x", "s", "^"], strict=False)}
    for ax, scale in zip(axs[0], scales, strict=True):
        i0 = next(r["point"] for r in recs if r["scale"] == scale)
        force, imp = axes[i0]
        w0 = force.wall
        Z = np.empty((len(ratio), len(Ke)))
        for a, k in enumerate(Ke):
            wall = MillsLockhorstContact(k, k * w0.Ke2 / w0.Ke1, k * w0.Be / w0.Ke1)
            for b, rr in enumerate(ratio):
                f = dataclasses.replace(force, wall=wall, Bd=rr * b_critical(force.Md, k))
                Z[b, a] = stability_margin(f, imp).margin
        ax.contourf(Ke, ratio, Z, levels=[-1e9, 0.0], colors=["#f4cccc"])
        ax.contour(Ke, ratio, Z, levels=[0.0], colors="k", linewidths=1.5)
        for c in cases:
            pts = [r for r in recs if r["scale"] == scale and r["case"] == c]
            for stable, color in ((True, "tab:green"), (False, "tab:red")):
                sel = [r for r in pts if r["measured"] == stable]
                # hollow circles and crosses, so the two cases of a point both show
                style = dict(facecolors="none", edgecolors=color) if markers[c] == "o" \
                    else dict(c=color)
                ax.scatter([r["Ke"] for r in sel], [r["ratio"] for r in sel],
                           marker=markers[c], s=70 if c == cases[0] else 35,
                           label=f"{c}: {'stable' if stable else 'unstable'}", **style)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall stiffness K_e1 = K_e2, N/m")
        ax.set_ylabel("B_d / B_critical (B_critical = 2 √(M_d K_e1))")
        ax.set_title(f"model scale {scale:g} (κ = {force.kappa:.2f}, m = {force.mass:.2f} kg)")
        ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    h, labels = axs[0][0].get_legend_handles_labels()
    h.append(Line2D([], [], color="k"))
    labels.append("predicted boundary (margin = 0)")
    fig.legend(h, labels, loc="lower center", ncol=4, fontsize=8)
    fig.suptitle("Force loop through the wall: predicted unstable region (shaded) "
                 "and measured runs")
    fig.tight_layout(rect=(0, 0.1, 1, 0.95))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
