"""Summary figures: the sum squared errors beside the paper's Table 1, and a sweep's metrics."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .style import CASE_COLORS, RC_PARAMS, save_figure

# --- Table 1 ---------------------------------------------------------------------------------

_SSE = [("sse_pos", "SSE(pos)", "m²", "Σ (x_d − x)², impedance axes"),
        ("sse_vel", "SSE(vel)", "(m/s)²", "Σ (ẋ_d − ẋ)², impedance axes"),
        ("sse_fe", "SSE(f_e)", "N²", "Σ (f_e − f_d)², force axes")]


def _fmt(v: float) -> str:
    if not np.isfinite(v):
        return "–"
    if v == 0:
        return "0"
    e = int(np.floor(np.log10(abs(v))))
    if -2 <= e <= 2:
        return f"{v:.3g}"
    if e == 3:
        return f"{float(f'{v:.3g}'):.0f}"
    m = v / 10**e
    return f"{m:.2g}×10{_sup(e)}"


def _sup(e: int) -> str:
    return str(e).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))


def _panel_title(key: str, label: str, unit: str, what: str, cases: list[str],
                 metrics: Mapping[str, dict], compare: Mapping[str, dict]) -> str:
    """A panel's title: the error, and with two cases the ratio first / second (and the paper's)."""
    title = f"{label} [{unit}]\n{what}"
    if len(cases) == 2:
        a, b = (float(metrics[c].get(key, np.nan)) for c in cases)
        title += f"\n{cases[0]} / {cases[1]} = {_fmt(a / b) if b else '∞'}"
        ra, rb = (compare.get(c, {}).get(key) for c in cases)
        if ra is not None and rb:
            title += f" (paper {_fmt(ra / rb)})"
    return title


def summary_figure(metrics: Mapping[str, dict], outdir: str | os.PathLike,
                   compare: Mapping[str, dict] | None = None,
                   keys: Sequence[str] | None = None) -> Path:
    """``sse_summary.png``: the sum squared errors of each case (Table 1).

    This run beside the reference values (``compare``, e.g. the paper's) when given.

    One panel per error, log scale, each bar labelled with its value; with
    exactly two cases each panel also gives the ratio first / second.
    """
    sse = [s for s in _SSE if keys is None or s[0] in keys]
    cases = list(metrics)
    compare = compare or {}
    has_ref = any(c in compare for c in cases)
    with plt.rc_context(RC_PARAMS):  # type: ignore[arg-type]
        fig, axs = plt.subplots(1, len(sse), figsize=(3.5 * len(sse) + 0.4, 4.0),
                                squeeze=False)
        width = 0.38 if has_ref else 0.6
        for p, (key, label, unit, what) in enumerate(sse):
            ax = axs[0, p]
            vals = []
            for c, case in enumerate(cases):
                col = CASE_COLORS[c % len(CASE_COLORS)]
                x = c - (width / 2 if has_ref else 0)
                v = float(metrics[case].get(key, np.nan))
                ax.bar(x, v, width, color=col, label="this run" if c == 0 else None)
                ax.text(x, v, _fmt(v), ha="center", va="bottom", fontsize=7)
                vals.append(v)
                ref = compare.get(case, {}).get(key)
                if ref is not None:
                    xr = c + width / 2
                    ax.bar(xr, ref, width, color=col, alpha=0.35, hatch="///",
                           edgecolor=col, label="paper" if c == 0 else None)
                    ax.text(xr, ref, _fmt(ref), ha="center", va="bottom", fontsize=7,
                            color="0.3")
                    vals.append(ref)
            ax.set_yscale("log")
            good = [v for v in vals if np.isfinite(v) and v > 0]
            if good:
                ax.set_ylim(min(good) / 8, max(good) * 12)
            ax.set_xticks(range(len(cases)), cases)
            ax.set_title(_panel_title(key, label, unit, what, cases, metrics, compare),
                         fontsize=8.5)
            ax.grid(axis="x", visible=False)
        if has_ref:
            handles = [plt.Rectangle((0, 0), 1, 1, color="0.4"),
                       plt.Rectangle((0, 0), 1, 1, fc="0.4", alpha=0.35, hatch="///",
                                     ec="0.4")]
            fig.legend(handles, ["this run", "paper (Table 1)"], loc="lower center",
                       ncol=2, frameon=False, bbox_to_anchor=(0.5, -0.02))
        fig.suptitle("Sum squared errors over the run (Table 1)", fontsize=10.5)
        fig.tight_layout(rect=(0, 0.05 if has_ref else 0, 1, 1))
        with contextlib.suppress(Exception):
            fig.align_ylabels(axs.ravel())
        return save_figure(fig, Path(outdir) / "sse_summary.png")


def _categories(rows: Sequence[Mapping], x: str | None) -> list[str] | None:
    """The x values as tick labels in the order of the sweep's points; None if all are numbers.

    A sweep over text values (an estimator, a learning rule) or lists plots
    them as categories, one tick each, at 0, 1, 2, ...
    """
    if x is None:
        return None
    values = [r.get(x) for r in sorted(rows, key=lambda r: r["point"])]
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return None
    return list(dict.fromkeys(str(v) for v in values))


def sweep_figure(rows: Sequence[Mapping], x: str | None, metrics: Sequence[str],
                 cases: Sequence[str], path: str | os.PathLike, *, log_y: bool = True,
                 title: str = "") -> Path:
    """Metrics of a sweep against one parameter: a panel per metric, a colour per case.

    Every completed row is a marker; where several rows share an x value (a
    grid over more than one parameter, or repeated seeds) a line joins the
    medians. Rows that failed are counted in the title, not drawn. With
    ``x=None`` the point index is the abscissa; a parameter with text values
    is drawn as categories, in the order of the sweep's points.

    Args:
        rows: table rows ({column: value}) with ``point``, ``case``, ``status``.
        x: parameter column for the abscissa (numbers or text), or None.
        metrics: metric columns, one panel each.
        cases: cases to draw, in order.
        path: PNG to write.
    """
    ok = [r for r in rows if r.get("status") in ("ok", "fault")]
    labels = _categories(rows, x)

    def abscissa(r: Mapping) -> float:
        v = r[x] if x else r["point"]
        return float(labels.index(str(v)) if labels is not None else v)

    n_failed = sum(r.get("status") not in ("ok", "fault") for r in rows)
    fig, axs = plt.subplots(len(metrics), 1, figsize=(7, 2.4 * len(metrics) + 0.6),
                            sharex=True, squeeze=False)
    for j, metric in enumerate(metrics):
        ax = axs[j, 0]
        for k, case in enumerate(cases):
            pts = [(abscissa(r), r.get(metric)) for r in ok if r["case"] == case]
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
    if labels is not None:
        axs[-1, 0].set_xticks(range(len(labels)), labels, rotation=20 if len(labels) > 3 else 0)
    note = f" ({n_failed} failed row(s) not shown)" if n_failed else ""
    fig.suptitle(f"{title}{note}", fontsize=10)
    return save_figure(fig, Path(path))
