"""The benchmark's figures from its rows and traces (matplotlib, imported only here).

* ``figures/heatmap_<arm>.png``: per arm, each compensator's median over seeds
  of its SSE(f_e) over ``none``'s at the same seed (the leaderboard's summary;
  log colour scale), compensator × scenario/variant.
* ``figures/forces_<arm>_<scenario>.png``: per arm and scenario, f_e(t) of each
  compensator at its best seed (least SSE(f_e) among its ok runs) against f_d(t),
  one panel per variant.
* ``figures/envelope_<arm>.png``: per arm, each compensator's largest delay and
  lowest actuator bandwidth (:mod:`.envelope`), when the grid has those scenarios.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .envelope import Envelope
from .grid import Grid
from .leaderboard import Stats, group_stats

__all__ = ["write_figures"]


def _safe(s: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in s)


def write_figures(grid: Grid, rows: list[dict], out: Path,
                  envelopes: list[Envelope] | None = None,
                  stats: Stats | None = None) -> list[str]:
    """Write the figures into ``out/figures``; their paths relative to ``out``.

    ``stats``: :func:`.leaderboard.group_stats`'s result when the caller has it.
    """
    from ...viz.bench import force_trace_figure, relative_sse_heatmap

    stats = group_stats(rows, grid.compensators) if stats is None else stats
    written = []
    for arm in grid.arms:
        env = [e for e in envelopes or [] if e.arm == arm.label]
        if any(e.max_delay is not None or e.min_bandwidth is not None for e in env):
            path = out / "figures" / f"envelope_{_safe(arm.label)}.png"
            envelope_figure(env, path, title=f"{arm.label}: robustness envelope")
            written.append(str(path.relative_to(out)))
        cols = [(s, v) for (a, s, v) in stats if a == arm.label]
        cols = sorted(dict.fromkeys(cols), key=lambda sv: (grid.scenarios.index(sv[0])
                                                            if sv[0] in grid.scenarios else 99,
                                                            sv[1]))
        if not cols:
            continue
        ratio = np.full((len(grid.compensators), len(cols)), np.nan)
        for j, (s, v) in enumerate(cols):
            # the leaderboard's number: the median of the per-seed ratio, faults +inf
            # (drawn "—" when they are the majority)
            med = {r["compensator"]: r["vs_none"].median for r in stats[(arm.label, s, v)]
                   if r["vs_none"] is not None}
            for i, c in enumerate(grid.compensators):
                if c in med:
                    ratio[i, j] = med[c]
        path = out / "figures" / f"heatmap_{_safe(arm.label)}.png"
        relative_sse_heatmap(ratio, grid.compensators, [f"{s} {v}".strip() for s, v in cols],
                             path, title=f"{arm.label}: median per-seed SSE(f_e) / none's")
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


def envelope_figure(envelopes: list[Envelope], path: Path, title: str = "") -> Path:
    """Two panels per arm: each compensator's largest delay and lowest bandwidth (log).

    A compensator that needs an ideal actuator (+∞) is drawn at the top of the
    bandwidth axis with an upward marker; one not tested is left out.
    """
    import matplotlib.pyplot as plt  # noqa: I001

    from ...viz import bench as _backend  # noqa: F401 (selects the Agg backend first)
    from ...viz.style import RC_PARAMS, save_figure

    names = [e.compensator for e in envelopes]
    y = np.arange(len(names))
    with plt.rc_context(RC_PARAMS):  # type: ignore[arg-type]
        fig, (ax_d, ax_b) = plt.subplots(1, 2, figsize=(7.0, 1.4 + 0.35 * len(names)),
                                         layout="constrained", sharey=True)
        d = [e.max_delay if e.max_delay is not None else np.nan for e in envelopes]
        ax_d.barh(y, d, color="tab:blue")
        ax_d.set_xlabel("largest delay, samples each side")
        ax_d.set_yticks(y, names)
        tested = [f for e in envelopes for f in e.bandwidths]
        top = 2.0 * max(tested) if tested else 1000.0
        for i, e in enumerate(envelopes):
            if e.min_bandwidth is None:
                continue
            inf = np.isinf(e.min_bandwidth)
            ax_b.plot(top if inf else e.min_bandwidth, i, "^" if inf else "o",
                      color="tab:red" if inf else "tab:green")
        ax_b.set_xscale("log")
        ax_b.set_xlabel("lowest actuator bandwidth, Hz (▲: needs an ideal one)")
        ax_d.invert_yaxis()
        fig.suptitle(title)
        return save_figure(fig, Path(path))
