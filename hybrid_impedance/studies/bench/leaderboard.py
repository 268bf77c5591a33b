"""The leaderboard: per arm, scenario and variant, each compensator's result over seeds.

A cell is (arm, scenario, variant); its samples are the seeds, paired across
compensators (every compensator runs every seed of the point). Per cell:

* **The ranking** is by the median SSE(f_e) over *every* seed, a run that
  faulted or raised counting as +∞ (worst): a fault is an outcome, ranked
  last, never dropped from the sample (:func:`scores`).
* **Ratios**: per seed, a compensator's SSE(f_e) over ``none``'s and over
  ``nn``'s at the same seed (its fault +∞); their median and a 95 % bootstrap
  percentile confidence interval (``scipy.stats.bootstrap``, Efron &
  Tibshirani 1993, 4999 resamples, a fixed seed), over the seeds where the
  reference ran ok (:func:`ratio_ci`).
* **Best**: the winner (least median) is "best" only when a two-sided paired
  Wilcoxon signed-rank test of it against every other compensator of the cell
  (``scipy.stats.wilcoxon``; faults +∞, so a seed where one faulted is the
  largest difference), Holm-corrected across those comparisons (Holm 1979),
  rejects equality at α = 0.05 for each; otherwise the cell is a tie of the
  winner and every compensator it is not separated from (:func:`verdict`).
  With n seeds the smallest exact two-sided p is 2 / 2ⁿ: one seed (``--quick``)
  separates nothing, five cannot reach 0.05 once corrected.

The other metrics' columns are quartiles over the runs that ended ``ok`` (a
faulted run's metrics cover fewer samples), with the faults counted beside them.

**Layered cases** (``hic-bench --controller-option``: ``nn+tank``, ...) are ranked in
their cells like any compensator, and compared with *their own* compensator without
the layers (:func:`layered_stats`, :func:`layered_markdown`): per seed, the layered
SSE(f_e) over the plain one's, with the impact overshoot and the contact lost after
the first settling beside it, plain → layered (issue 28's targets are stated so).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .layers import layer_suffix, plain_compensator
from .statistics import quartiles, ratio_ci, scores, verdict

__all__ = ["KEY_METRICS", "LAYERED_METRICS", "Stats", "group_stats", "layered_markdown",
           "layered_stats", "leaderboard_markdown", "summary_markdown"]

#: (column, heading) of the leaderboard's metrics, the ranking's first.
KEY_METRICS = [("sse_fe", "SSE(f_e) N²"), ("rms_fe_error", "RMS f err N"),
               ("impact_overshoot", "overshoot N"), ("force_settling_time", "settle s"),
               ("fe_steady_error", "steady err N"), ("rms_pos_error", "RMS pos err m"),
               ("rms_torque", "RMS τ N·m"), ("contact_losses", "contact losses"),
               ("cost_us", "cost µs")]
#: (column, heading) of the layered comparison's plain → layered metrics (medians, ok runs).
LAYERED_METRICS = [("impact_overshoot", "overshoot N"),
                   ("contact_losses_after_settling", "losses after settling")]
def group_stats(rows: Sequence[dict], compensators: Sequence[str] | None = None
                ) -> dict[tuple[str, str, str], list[dict]]:
    """(arm, scenario, variant) → one record per compensator, ranked.

    A record: ``compensator``, ``runs``, ``ok``, ``faults``, ``errors``, per key
    metric ``(q1, median, q3)`` over the ok runs or None, ``score`` (the median
    SSE(f_e) over every seed, faults +∞), ``vs_none`` and ``vs_nn``
    (:class:`.statistics.RatioCI` or None), ``p_holm`` (against the cell's winner; None for
    the winner) and, on the first record only, ``verdict`` (:class:`.statistics.CellVerdict`).
    Ranked by ``score``, then by faults.
    """
    groups: dict[tuple[str, str, str], dict[str, list[dict]]] = {}
    for r in rows:
        g = groups.setdefault((r["arm"], r["scenario"], r["variant"]), {})
        g.setdefault(r["compensator"], []).append(r)
    out = {}
    for key, by_comp in groups.items():
        order = [c for c in (compensators or []) if c in by_comp] + \
            [c for c in by_comp if c not in (compensators or [])]
        seeds = sorted({r["seed"] for rs in by_comp.values() for r in rs})
        score = {c: scores(by_comp[c], seeds) for c in order}
        recs = []
        for c in order:
            rs = by_comp[c]
            ok = [r for r in rs if r["status"] == "ok"]
            rec: dict[str, Any] = {"compensator": c, "runs": len(rs), "ok": len(ok),
                                   "faults": sum(r["status"] == "fault" for r in rs),
                                   "errors": sum(r["status"] == "error" for r in rs),
                                   "score": float(np.median(score[c])),
                                   "vs_none": ratio_ci(score[c], score["none"])
                                   if "none" in score else None,
                                   "vs_nn": ratio_ci(score[c], score["nn"])
                                   if "nn" in score else None}
            for m, _ in KEY_METRICS:
                rec[m] = quartiles([r.get(m) for r in ok])
            recs.append(rec)
        recs.sort(key=lambda rec: (rec["score"], rec["faults"] + rec["errors"]))
        v = verdict(score, [rec["compensator"] for rec in recs])
        for rec in recs:
            rec["p_holm"] = v.p_holm.get(rec["compensator"])
        if recs:
            recs[0]["verdict"] = v
        out[key] = recs
    return out


def _fmt(q: tuple[float, float, float] | None) -> str:
    if q is None:
        return "—"
    return f"{q[1]:.3g} [{q[2] - q[0]:.2g}]"


def _ratio(rec: dict, key: str = "vs_none") -> str:
    """A compensator's median ratio and its CI, with its faults (``(2 f)``)."""
    faults = rec["faults"] + rec["errors"]
    mark = f" ({faults} f)" if faults else ""
    r = rec.get(key)
    if r is None:
        return "—" + mark
    return r.text() + mark


def _p(v: float | None) -> str:
    return "" if v is None else f"{v:.2g}"


Stats = dict[tuple[str, str, str], list[dict]]


def summary_markdown(rows: Sequence[dict], compensators: Sequence[str] | None = None,
                     stats: Stats | None = None) -> str:
    """Per arm, compensator × scenario: the median SSE(f_e) ratio to ``none``, its 95 % CI.

    A cell reads ``0.003 [0.002, 0.004]`` (the median over seeds of the
    compensator's SSE(f_e) over ``none``'s at the same seed, its fault +∞,
    and the bootstrap interval), ``(2 f)`` counting the seeds that faulted or
    raised; the last column counts the cells where the compensator is best
    (separated from every other by the Holm-corrected signed-rank test), and the
    last row names each column's best, or its tie. ``stats``: :func:`group_stats`'s
    result when the caller has it (its bootstraps are the cost).
    """
    stats = group_stats(rows, compensators) if stats is None else stats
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
        verdicts = [stats[k][0]["verdict"] if stats[k] else None for k in keys]
        for c in order:
            cells = []
            for k in keys:
                recs = {r["compensator"]: r for r in stats[k]}
                cells.append(_ratio(recs[c]) if c in recs else "")
            wins = sum(v is not None and v.separated and v.winner == c for v in verdicts)
            lines.append(f"| {c} | " + " | ".join(cells) + f" | {wins} |")
        lines += ["| best | " + " | ".join(v.text() if v else "—" for v in verdicts) + " | |",
                  ""]
    return "\n".join(lines)


def layered_stats(rows: Sequence[dict]) -> dict[tuple[str, str, str], list[dict]]:
    """(arm, scenario, variant) → one record per layered case whose plain compensator ran.

    A record: ``compensator`` (the plain one), ``layers`` (the suffix), ``runs``,
    ``faults`` and ``plain_faults`` (faults or errors of the layered and the plain
    case), ``plain_score`` (the plain case's median SSE(f_e), faults +∞), ``ratio``
    (:class:`.statistics.RatioCI` of the layered SSE(f_e) over the plain one's at the same seed,
    the layered fault +∞, over the seeds where the plain one ran ok), and per
    :data:`LAYERED_METRICS` key ``(plain median, layered median)`` over each case's ok
    runs (None where no ok run has the value; ``contact_losses_after_settling`` is
    None for a run that never settled), and ``unsettled``: (plain, layered) counts of
    ok runs that never settled.
    """
    groups: dict[tuple[str, str, str], dict[str, list[dict]]] = {}
    for r in rows:
        g = groups.setdefault((r["arm"], r["scenario"], r["variant"]), {})
        g.setdefault(r["compensator"], []).append(r)
    out: dict[tuple[str, str, str], list[dict]] = {}
    for key, by_case in groups.items():
        seeds = sorted({r["seed"] for rs in by_case.values() for r in rs})
        recs = []
        for case, rs in by_case.items():
            suffix, plain = layer_suffix(case), plain_compensator(case)
            if suffix is None or plain not in by_case:
                continue
            base = by_case[plain]
            x, ref = scores(rs, seeds), scores(base, seeds)
            rec: dict[str, Any] = {
                "compensator": plain, "layers": suffix, "runs": len(rs),
                "faults": sum(r["status"] != "ok" for r in rs),
                "plain_faults": sum(r["status"] != "ok" for r in base),
                "plain_score": float(np.median(ref)), "ratio": ratio_ci(x, ref)}
            for m, _ in LAYERED_METRICS:
                rec[m] = tuple(_median([r.get(m) for r in side if r["status"] == "ok"])
                               for side in (base, rs))
            rec["unsettled"] = tuple(sum(r["status"] == "ok" and r.get(
                "first_settling_time", 0.0) is None for r in side) for side in (base, rs))
            recs.append(rec)
        if recs:
            out[key] = recs
    return out


def _median(values: Sequence[Any]) -> float | None:
    q = quartiles(values)
    return None if q is None else q[1]


def _arrow(pair: tuple[float | None, float | None]) -> str:
    return " → ".join("—" if v is None else f"{v:.3g}" for v in pair)


def layered_markdown(rows: Sequence[dict]) -> str:
    """Each compensator with the layers against itself without them, per arm and cell.

    Empty when the rows hold no layered case. A row reads the plain case's median
    SSE(f_e), the layered one's over it per seed (median and bootstrap 95 % CI, the
    layered fault +∞; below 0.2 meets issue 28's "5× below its own value"), then the
    medians plain → layered of the impact overshoot and of the contact lost after the
    first settling (``(u unsettled)``: ok runs that never settled, left out of that
    median), and the faults.
    """
    stats = layered_stats(rows)
    if not stats:
        return ""
    lines = ["## The passivity layers: each compensator against itself", "",
             "Per cell, each compensator with the layers (`+tank`, `+guard`, `+tank+guard`) "
             "against the same compensator without them at the same seeds: the plain median "
             "SSE(f_e), the median over seeds of layered / plain with its bootstrap 95 % CI "
             "(a layered fault +∞), and the medians plain → layered of the impact overshoot "
             "and of the contacts lost after the first settling (the first 0.1 s in contact "
             "with the force within 5 % of its largest target; `(u unsettled)`: ok runs that "
             "never settled). Faults: plain, layered.", ""]
    head = ["cell", "compensator", "layers", "plain SSE(f_e) N²", "layered / plain [95 % CI]"] \
        + [f"{h} plain → layered" for _, h in LAYERED_METRICS] + ["faults"]
    for arm in dict.fromkeys(a for a, _, _ in stats):
        lines += [f"### {arm}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for (a, scenario, variant), recs in stats.items():
            if a != arm:
                continue
            cell = scenario + (f" {variant}" if variant else "")
            for rec in recs:
                losses = _arrow(rec["contact_losses_after_settling"])
                if any(rec["unsettled"]):
                    losses += " ({} → {} unsettled)".format(*rec["unsettled"])
                cells = [cell, rec["compensator"], rec["layers"], f"{rec['plain_score']:.3g}",
                         rec["ratio"].text() if rec["ratio"] else "—",
                         _arrow(rec["impact_overshoot"]), losses,
                         f"{rec['plain_faults']}, {rec['faults']}"]
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def leaderboard_markdown(rows: Sequence[dict], compensators: Sequence[str] | None = None,
                         envelope: str | None = None, stats: Stats | None = None) -> str:
    """The leaderboard as Markdown: a summary per arm, the envelope, one table per cell.

    Tables follow the rows' order (the grid's: arms, then scenarios, then
    variants). ``envelope``: the robustness envelope's section
    (:func:`.envelope.envelope_markdown`), when the grid has its scenarios;
    ``stats``: :func:`group_stats`'s result when the caller has it.
    """
    stats = group_stats(rows, compensators) if stats is None else stats
    lines = ["# hic-bench leaderboard", "",
             "## Summary: SSE(f_e) relative to none, per seed", "",
             "Per arm, each compensator's median over seeds of its SSE(f_e) divided by "
             "none's at the same seed, and in brackets its bootstrap 95 % confidence "
             "interval (percentile, 4999 resamples); a seed that faulted or raised counts as "
             "+∞ (worst), it is not dropped; (k f): k seeds faulted or raised. `best`: the "
             "cell's least median, where a paired Wilcoxon signed-rank test against every "
             "other compensator, Holm-corrected across the cell, separates it at α = 0.05; "
             "otherwise `tie:` and the compensators it is not separated from.", "",
             summary_markdown(rows, compensators, stats), ""]
    layered = layered_markdown(rows)
    if layered:
        lines += [layered, ""]
    if envelope:
        lines += [envelope, ""]
    lines += ["## Per cell", "",
              "Per arm, scenario and variant, ranked by the median SSE(f_e) over every seed "
              "(faults +∞): the ratios to none and to nn (median over seeds of the paired "
              "ratio, bootstrap 95 % CI, over the seeds where the reference ran ok); p: the "
              "Holm-adjusted two-sided signed-rank p against the rank-1 compensator; then "
              "each metric's median and, in brackets, interquartile range over the runs "
              "that ended ok.", ""]
    head = ["rank", "compensator", "ok/runs", "faults", "errors", "/none [95 % CI]",
            "/nn [95 % CI]", "p"] + [h for _, h in KEY_METRICS]
    for (arm, scenario, variant), recs in stats.items():
        title = f"{scenario}" + (f" {variant}" if variant else "")
        v = recs[0]["verdict"] if recs else None
        lines += [f"### {arm}: {title}", "", f"best: {v.text() if v else '—'}", "",
                  "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for i, rec in enumerate(recs, 1):
            cells = [str(i) if math.isfinite(rec["score"]) else "—", rec["compensator"],
                     f"{rec['ok']}/{rec['runs']}", str(rec["faults"]), str(rec["errors"]),
                     rec["vs_none"].text() if rec["vs_none"] else "—",
                     rec["vs_nn"].text() if rec["vs_nn"] else "—", _p(rec["p_holm"])]
            cells += [_fmt(rec[m]) for m, _ in KEY_METRICS]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)
