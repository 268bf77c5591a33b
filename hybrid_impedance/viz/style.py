"""The figures' shared look: case colours, matplotlib settings, and an atomic save.

Used by :mod:`.figures` (per-run figures) and :mod:`.summary` (Table 1, sweeps), so
that neither imports the other.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CASE_COLORS = ["#c0392b", "#1f5fa8", "#2e8b57", "#8e44ad", "#d68910", "#17a2b8"]
"""Colour of the i-th case in comparison figures."""

RC_PARAMS: dict[str, Any] = {
    "font.size": 9, "axes.titlesize": 9.5, "axes.labelsize": 9, "legend.fontsize": 8,
    "xtick.labelsize": 8, "ytick.labelsize": 8, "lines.linewidth": 1.4,
    "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6,
    "axes.spines.top": False, "axes.spines.right": False,
    "legend.framealpha": 0.85, "legend.edgecolor": "0.8", "figure.dpi": 100,
}
"""matplotlib settings of every figure (``plt.rc_context(RC_PARAMS)``)."""


def save_figure(fig: Any, path: Path) -> Path:
    """Save ``fig`` as a 150-dpi PNG at ``path`` atomically (a temporary file, then a rename).

    A reader never sees a half-written figure; the figure is closed afterwards.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=150)
    os.replace(tmp, path)
    plt.close(fig)
    return path
