"""Figures of a run (the paper's Figures 6–11). Imports matplotlib; opt-in."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .simulation import SimulationResult  # noqa: E402

_LIN = {"x": "x", "y": "y", "z": "z"}


def _unit(axis: str, kind: str) -> str:
    rot = axis.startswith("r")
    return {"pos": "rad" if rot else "m", "force": "N·m" if rot else "N",
            "acc": "rad/s²" if rot else "m/s²"}[kind]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=130)
    os.replace(tmp, path)
    plt.close(fig)
    return path


def case_figures(r: SimulationResult, name: str, outdir: str | os.PathLike) -> list[Path]:
    """Write the four figures of one case; returns their paths.

    * ``<name>_positions.png`` — reference and actual task positions (Fig. 6 top).
    * ``<name>_eps_phi.png`` — training signal ε and network output Φ (Fig. 6 bottom, Fig. 9).
    * ``<name>_force_torque.png`` — f_d and f_e, joint torques (Fig. 7, 10).
    * ``<name>_errors.png`` — force error and position error (Fig. 8, 11).
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    t, axes, F = r.t, r.axes, r.force_mask
    paths = []

    fig, axs = plt.subplots(len(axes), 1, figsize=(7, 2.2 * len(axes)), sharex=True,
                            squeeze=False)
    for j, a in enumerate(axes):
        ax = axs[j, 0]
        ax.plot(t, r.x[:, j], "-", label="actual x")
        ax.plot(t, r.x_ref[:, j], "-.", label="reference x_d")
        ax.set_ylabel(f"task {a} [{_unit(a, 'pos')}]")
        ax.set_title(f"{'force' if F[j] else 'impedance'} axis {a}", fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{name}: reference and actual positions", fontsize=10)
    paths.append(_save(fig, out / f"{name}_positions.png"))

    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j, a in enumerate(axes):
        axs[0].plot(t, r.eps[:, j], "-" if j == 0 else "-.", label=f"ε {a}")
        axs[1].plot(t, r.phi[:, j], "-" if j == 0 else "-.", label=f"Φ {a}")
    axs[0].set_ylabel("ε [m/s²]")
    axs[1].set_ylabel("Φ [m/s²]")
    axs[1].set_xlabel("t [s]")
    for ax in axs:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name}: force-impedance error signal ε and NN output Φ", fontsize=10)
    paths.append(_save(fig, out / f"{name}_eps_phi.png"))

    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j in np.flatnonzero(F):
        axs[0].plot(t, r.f_e[:, j], "-", label=f"f_e {axes[j]}")
        axs[0].plot(t, r.f_d[:, j], "-.", label=f"f_d {axes[j]}")
    axs[0].set_ylabel("force [N]")
    for i in range(r.tau.shape[1]):
        axs[1].plot(t, r.tau[:, i], label=f"τ joint {i + 1}")
    axs[1].set_ylabel("τ [N·m]")
    axs[1].set_xlabel("t [s]")
    for ax in axs:
        ax.legend(fontsize=8, ncol=2)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name}: reference and contact force, joint torques", fontsize=10)
    paths.append(_save(fig, out / f"{name}_force_torque.png"))

    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j in np.flatnonzero(F):
        axs[0].plot(t, r.f_e[:, j] - r.f_d[:, j], label=f"e_f {axes[j]} = f_e − f_d")
    axs[0].set_ylabel("force error [N]")
    for j in np.flatnonzero(~F):
        axs[1].plot(t, r.e[:, j], label=f"e {axes[j]} = x_d − x")
    axs[1].set_ylabel("position error [m | rad]")
    axs[1].set_xlabel("t [s]")
    for ax in axs:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name}: contact force error and coordinate error", fontsize=10)
    paths.append(_save(fig, out / f"{name}_errors.png"))
    return paths


def summary_figure(metrics: Mapping[str, dict], outdir: str | os.PathLike,
                   compare: Mapping[str, dict] | None = None) -> Path:
    """Bar chart (log scale) of SSE per case, beside reference values if given."""
    keys = ["sse_pos", "sse_vel", "sse_fe"]
    cases = list(metrics)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    width = 0.8 / max(1, len(cases) * (2 if compare else 1))
    k = 0
    for c in cases:
        vals = [max(metrics[c].get(m, np.nan), 1e-12) for m in keys]
        ax.bar(np.arange(3) + k * width, vals, width, label=f"{c} (this run)")
        k += 1
        if compare and c in compare:
            ref = [compare[c].get(m, np.nan) for m in keys]
            ax.bar(np.arange(3) + k * width, ref, width, label=f"{c} (paper)", alpha=0.5)
            k += 1
    ax.set_xticks(np.arange(3) + width * (k - 1) / 2, ["SSE(pos)", "SSE(vel)", "SSE(f_e)"])
    ax.set_yscale("log")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    ax.set_title("Sum squared errors (Table 1)", fontsize=10)
    return _save(fig, Path(outdir) / "sse_summary.png")


def sweep_figure(rows: Sequence[Mapping], x: str | None, metrics: Sequence[str],
                 cases: Sequence[str], path: str | os.PathLike, *, log_y: bool = True,
                 title: str = "") -> Path:
    """Metrics of a sweep against one parameter: a panel per metric, a colour per case.

    Every completed row is a marker; where several rows share an x value (a
    grid over more than one parameter, or repeated seeds) a line joins the
    medians. Rows that failed are counted in the title, not drawn. With
    ``x=None`` the point index is the abscissa.

    Args:
        rows: table rows ({column: value}) with ``point``, ``case``, ``status``.
        x: parameter column for the abscissa (numeric), or None.
        metrics: metric columns, one panel each.
        cases: cases to draw, in order.
        path: PNG to write.
    """
    ok = [r for r in rows if r.get("status") in ("ok", "fault")]
    n_failed = sum(r.get("status") not in ("ok", "fault") for r in rows)
    fig, axs = plt.subplots(len(metrics), 1, figsize=(7, 2.4 * len(metrics) + 0.6),
                            sharex=True, squeeze=False)
    for j, metric in enumerate(metrics):
        ax = axs[j, 0]
        for k, case in enumerate(cases):
            pts = [(float(r[x] if x else r["point"]), r.get(metric)) for r in ok
                   if r["case"] == case]
            pts = [(a, float(b)) for a, b in pts if isinstance(b, int | float)
                   and np.isfinite(b) and (b > 0 or not log_y)]
            if not pts:
                continue
            xs, ys = np.array(pts).T
            color = f"C{k}"
            ax.plot(xs, ys, "o", ms=3.5, color=color, alpha=0.6,
                    label=case if len(set(xs)) == len(xs) else None)
            ux = np.unique(xs)
            if len(ux) > 1:
                med = [np.median(ys[xs == u]) for u in ux]
                ax.plot(ux, med, "-", color=color,
                        label=None if len(set(xs)) == len(xs) else f"{case} (median)")
        if log_y:
            ax.set_yscale("log")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    axs[-1, 0].set_xlabel(x or "point")
    note = f" ({n_failed} failed row(s) not shown)" if n_failed else ""
    fig.suptitle(f"{title}{note}", fontsize=10)
    return _save(fig, Path(path))
