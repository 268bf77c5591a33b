"""The compensator benchmark's figures: a heat map of relative SSE, and force traces.

Plain data in (``hic-bench`` computes the medians and reads the traces), PNGs out.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from .style import CASE_COLORS, RC_PARAMS, save_figure  # noqa: E402

__all__ = ["force_trace_figure", "relative_sse_heatmap"]

#: The case colours, then more: the benchmark compares seven compensators or more.
COLORS = CASE_COLORS + ["#7f7f7f", "#bcbd22", "#e377c2", "#8c564b", "#17becf"]


def relative_sse_heatmap(ratio: np.ndarray, compensators: Sequence[str],
                         columns: Sequence[str], path: str | os.PathLike,
                         title: str = "") -> Path:
    """A compensator × scenario/variant heat map of median SSE(f_e) / that of ``none``.

    Args:
        ratio: (len(compensators), len(columns)); NaN where nothing ran ok.
        columns: ``scenario variant`` labels.
    """
    ratio = np.asarray(ratio, dtype=float)
    finite = ratio[np.isfinite(ratio) & (ratio > 0)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.1, 10.0)
    span = max(abs(np.log10(lo)), abs(np.log10(hi)), 1.0)
    with plt.rc_context(RC_PARAMS):  # type: ignore[arg-type]
        fig, ax = plt.subplots(figsize=(3.6 + 0.8 * len(columns),
                                                 1.6 + 0.42 * len(compensators)),
                               layout="constrained")
        shown = np.where(np.isfinite(ratio) & (ratio > 0), ratio, np.nan)
        im = ax.imshow(shown, cmap="RdBu_r", norm=LogNorm(10**-span, 10**span), aspect="auto")
        for i in range(ratio.shape[0]):
            for j in range(ratio.shape[1]):
                v = ratio[i, j]
                ax.text(j, i, "—" if not np.isfinite(v) else f"{v:.2g}", ha="center",
                        va="center", fontsize=7)
        ax.set_xticks(range(len(columns)), columns, rotation=45, ha="right")
        ax.set_yticks(range(len(compensators)), compensators)
        ax.grid(False)
        fig.colorbar(im, ax=ax, label="median SSE(f_e) / none's")
        ax.set_title(title)
        return save_figure(fig, Path(path))


def force_trace_figure(panels: Sequence[tuple[str, dict, tuple | None]],
                       path: str | os.PathLike, title: str = "") -> Path:
    """f_e(t) of each compensator against f_d(t), one panel per variant.

    Args:
        panels: (subtitle, {compensator: (t, f_e)}, (t, f_d) or None) per panel.
    """
    n = max(1, len(panels))
    cols = min(n, 3)
    rows = -(-n // cols)
    with plt.rc_context(RC_PARAMS):  # type: ignore[arg-type]
        fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows),
                                 layout="constrained", squeeze=False)
        for ax, (sub, traces, fd) in zip(axes.flat, panels):
            if fd is not None:
                ax.plot(fd[0], fd[1], "k--", lw=1.0, label="f_d")
            for i, (comp, (t, fe)) in enumerate(traces.items()):
                ax.plot(t, fe, color=COLORS[i % len(COLORS)], lw=1.0, label=comp)
            ax.set_title(sub)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("f_e (N)")
        for ax in list(axes.flat)[len(panels):]:
            ax.set_visible(False)
        axes.flat[0].legend(loc="best", fontsize=7)
        fig.suptitle(title)
        return save_figure(fig, Path(path))
