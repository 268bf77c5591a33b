"""The benchmark's figures from its rows and traces (matplotlib, imported only here).

* ``figures/heatmap_<arm>.png``: per arm, each compensator's median SSE(f_e)
  relative to ``none``'s (log colour scale), compensator × scenario/variant.
* ``figures/forces_<arm>_<scenario>.png``: per arm and scenario, f_e(t) of each
  compensator at its best seed (least SSE(f_e) among its ok runs) against f_d(t),
  one panel per variant.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .grid import Grid
from .leaderboard import group_stats

__all__ = ["write_figures"]


def _safe(s: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in s)


def write_figures(grid: Grid, rows: list[dict], out: Path) -> list[str]:
    """Write the figures into ``out/figures``; their paths relative to ``out``."""
    from ..viz.bench import force_trace_figure, relative_sse_heatmap

    stats = group_stats(rows, grid.compensators)
    written = []
    for arm in grid.arms:
        cols = [(s, v) for (a, s, v) in stats if a == arm.label]
        cols = sorted(dict.fromkeys(cols), key=lambda sv: (grid.scenarios.index(sv[0])
                                                            if sv[0] in grid.scenarios else 99,
                                                            sv[1]))
        if not cols:
            continue
        ratio = np.full((len(grid.compensators), len(cols)), np.nan)
        for j, (s, v) in enumerate(cols):
            med = {r["compensator"]: r["sse_fe"][1] for r in stats[(arm.label, s, v)]
                   if r["sse_fe"] is not None}
            ref = med.get("none")
            for i, c in enumerate(grid.compensators):
                if ref and c in med:
                    ratio[i, j] = med[c] / ref
        path = out / "figures" / f"heatmap_{_safe(arm.label)}.png"
        relative_sse_heatmap(ratio, grid.compensators, [f"{s} {v}".strip() for s, v in cols],
                             path, title=f"{arm.label}: median SSE(f_e) relative to none")
        written.append(str(path.relative_to(out)))
        for s in grid.scenarios:
            panels = _panels(grid, rows, out, arm.label, s)
            if panels:
                path = out / "figures" / f"forces_{_safe(arm.label)}_{_safe(s)}.png"
                force_trace_figure(panels, path, title=f"{arm.label}, {s}: f_e at each "
                                   "compensator's best seed")
                written.append(str(path.relative_to(out)))
    return written


def _panels(grid: Grid, rows: list[dict], out: Path, arm: str, scenario: str) -> list:
    panels = []
    points = {(p.variant, p.seed): p for p in grid.points
              if p.arm == arm and p.scenario == scenario}
    for variant in dict.fromkeys(v for v, _ in points):
        traces, fd = {}, None
        for c in grid.compensators:
            ok = [r for r in rows if r["arm"] == arm and r["scenario"] == scenario
                  and r["variant"] == variant and r["compensator"] == c
                  and r["status"] == "ok" and r.get("sse_fe") is not None]
            if not ok:
                continue
            best = min(ok, key=lambda r: r["sse_fe"])
            f = out / "traces" / f"{points[(variant, best['seed'])].file_key}.npz"
            if not f.exists():
                continue
            with np.load(f) as z:
                if f"t/{c}" not in z:
                    continue
                traces[c] = (z[f"t/{c}"], z[f"f_e/{c}"])
                if fd is None:
                    fd = (z[f"t/{c}"], z[f"f_d/{c}"])
        if traces:
            panels.append((variant or scenario, traces, fd))
    return panels
