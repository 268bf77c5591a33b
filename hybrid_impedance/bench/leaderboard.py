"""The leaderboard: per arm, scenario and variant, each compensator's medians over seeds.

Statistics are over the runs that ended ``ok``; a run that stopped on a fault
(its metrics cover fewer samples) or raised is counted in the ``faults`` /
``errors`` columns, never hidden and never mixed into the medians. Compensators
are ranked by the median SSE(f_e); one with no ``ok`` run ranks last.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["KEY_METRICS", "group_stats", "leaderboard_markdown", "quartiles",
           "summary_markdown"]

#: (column, heading) of the leaderboard's metrics, the ranking's first.
KEY_METRICS = [("sse_fe", "SSE(f_e) N²"), ("rms_fe_error", "RMS f err N"),
               ("impact_overshoot", "overshoot N"), ("force_settling_time", "settle s"),
               ("fe_steady_error", "steady err N"), ("rms_pos_error", "RMS pos err m"),
               ("rms_torque", "RMS τ N·m"), ("contact_losses", "contact losses"),
               ("cost_us", "cost µs")]


def quartiles(values: Sequence[float | None]) -> tuple[float, float, float] | None:
    """(25th percentile, median, 75th percentile), numpy's linear rule; None if empty."""
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    if not v:
        return None
    q1, q2, q3 = np.percentile(v, [25, 50, 75])
    return float(q1), float(q2), float(q3)


def group_stats(rows: Sequence[dict], compensators: Sequence[str] | None = None
                ) -> dict[tuple[str, str, str], list[dict]]:
    """(arm, scenario, variant) → one record per compensator, ranked.

    A record: ``compensator``, ``runs``, ``ok``, ``faults``, ``errors``, and per
    key metric ``(q1, median, q3)`` or None; ranked by the median SSE(f_e).
    """
    groups: dict[tuple[str, str, str], dict[str, list[dict]]] = {}
    for r in rows:
        g = groups.setdefault((r["arm"], r["scenario"], r["variant"]), {})
        g.setdefault(r["compensator"], []).append(r)
    out = {}
    for key, by_comp in groups.items():
        order = [c for c in (compensators or []) if c in by_comp] + \
            [c for c in by_comp if c not in (compensators or [])]
        recs = []
        for c in order:
            rs = by_comp[c]
            ok = [r for r in rs if r["status"] == "ok"]
            rec: dict[str, Any] = {"compensator": c, "runs": len(rs), "ok": len(ok),
                                   "faults": sum(r["status"] == "fault" for r in rs),
                                   "errors": sum(r["status"] == "error" for r in rs)}
            for m, _ in KEY_METRICS:
                rec[m] = quartiles([r.get(m) for r in ok])
            recs.append(rec)
        recs.sort(key=lambda rec: (rec["sse_fe"] is None,
                                   rec["sse_fe"][1] if rec["sse_fe"] else 0.0))
        out[key] = recs
    return out


def _fmt(q: tuple[float, float, float] | None) -> str:
    if q is None:
        return "—"
    return f"{q[1]:.3g} [{q[2] - q[0]:.2g}]"


def _ratio(rec: dict, none: dict | None) -> str:
    """A compensator's median SSE(f_e) over ``none``'s, with its faults (``2 f``)."""
    faults = rec["faults"] + rec["errors"]
    mark = f" ({faults} f)" if faults else ""
    if rec["sse_fe"] is None:
        return "—" + mark
    if none is None or none["sse_fe"] is None or not none["sse_fe"][1] > 0:
        return f"{rec['sse_fe'][1]:.3g} N²" + mark
    return f"{rec['sse_fe'][1] / none['sse_fe'][1]:.3g}" + mark


def summary_markdown(rows: Sequence[dict], compensators: Sequence[str] | None = None) -> str:
    """Per arm, compensator × scenario: the median SSE(f_e) relative to ``none``'s.

    A cell reads ``0.003`` (the compensator's median over seeds, of its ok runs,
    divided by ``none``'s at the same scenario and variant), ``(2 f)`` counting
    the seeds that faulted or raised; the last column counts the scenarios where
    the compensator ranks first, and the last row names each column's best.
    """
    stats = group_stats(rows, compensators)
    arms = list(dict.fromkeys(a for a, _, _ in stats))
    lines = []
    for arm in arms:
        keys = [k for k in stats if k[0] == arm]
        comps = list(dict.fromkeys(rec["compensator"] for k in keys for rec in stats[k]))
        order = [c for c in (compensators or []) if c in comps] + \
            [c for c in comps if c not in (compensators or [])]
        heads = [f"{s}" + (f" {v}" if v else "") for _, s, v in keys]
        lines += [f"### {arm}", "", "| compensator | " + " | ".join(heads) + " | best in |",
                  "|---|" + "---:|" * len(keys) + "---:|"]
        best = [next((r["compensator"] for r in stats[k] if r["sse_fe"]), "—") for k in keys]
        for c in order:
            cells = []
            for k in keys:
                recs = {r["compensator"]: r for r in stats[k]}
                cells.append(_ratio(recs[c], recs.get("none")) if c in recs else "")
            wins = sum(b == c for b in best)
            lines.append(f"| {c} | " + " | ".join(cells) + f" | {wins} |")
        lines += ["| best | " + " | ".join(best) + " | |", ""]
    return "\n".join(lines)


def leaderboard_markdown(rows: Sequence[dict], compensators: Sequence[str] | None = None) -> str:
    """The leaderboard as Markdown: a summary per arm, then one table per arm, scenario, variant.

    Tables follow the rows' order (the grid's: arms, then scenarios, then variants).
    """
    stats = group_stats(rows, compensators)
    lines = ["# hic-bench leaderboard", "",
             "## Summary: median SSE(f_e) relative to none", "",
             "Per arm, each compensator's median SSE(f_e) over the seeds that ended ok, "
             "divided by none's at the same scenario and variant (below 1: better than no "
             "compensation); (k f): k seeds faulted or raised and are not in the median.", "",
             summary_markdown(rows, compensators), "",
             "Per arm, scenario and variant: each compensator's median over seeds and, in "
             "brackets, the interquartile range (75th − 25th percentile), over the runs that "
             "ended ok; ranked by the median SSE(f_e). Runs that stopped on a fault or raised "
             "are counted, not included in the statistics.", ""]
    head = ["rank", "compensator", "ok/runs", "faults", "errors"] + [h for _, h in KEY_METRICS]
    for (arm, scenario, variant), recs in stats.items():
        title = f"{scenario}" + (f" {variant}" if variant else "")
        lines += [f"## {arm}: {title}", "", "| " + " | ".join(head) + " |",
                  "|" + "---|" * len(head)]
        for i, rec in enumerate(recs, 1):
            cells = [str(i) if rec["sse_fe"] else "—", rec["compensator"],
                     f"{rec['ok']}/{rec['runs']}", str(rec["faults"]), str(rec["errors"])]
            cells += [_fmt(rec[m]) for m, _ in KEY_METRICS]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)
