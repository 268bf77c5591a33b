"""The benchmark's statistics on paired seeds: ranking scores, ratio CIs, Holm–Wilcoxon.

The primitives of :mod:`.leaderboard` (its docstring says how a cell is ranked and
when a winner is "best"): :func:`scores` (a fault is +∞, ranked last, never
dropped), :func:`ratio_ci` (the median of paired ratios and its bootstrap 95 %
percentile interval, ``scipy.stats.bootstrap``, Efron & Tibshirani 1993),
:func:`holm` (Holm 1979, step-down) and :func:`verdict` (the winner is "best" only
where a two-sided paired Wilcoxon signed-rank test, Holm-corrected across the
cell, separates it from every other compensator).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["ALPHA", "BOOTSTRAP_RESAMPLES", "CellVerdict", "RatioCI", "holm", "quartiles",
           "ratio_ci", "scores", "verdict"]

#: The family-wise significance level of a cell's "best".
ALPHA = 0.05
#: Bootstrap resamples of a ratio's confidence interval.
BOOTSTRAP_RESAMPLES = 4999


def quartiles(values: Sequence[float | None]) -> tuple[float, float, float] | None:
    """(25th percentile, median, 75th percentile), numpy's linear rule; None if empty."""
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    if not v:
        return None
    q1, q2, q3 = np.percentile(v, [25, 50, 75])
    return float(q1), float(q2), float(q3)


def scores(rows: Sequence[dict], seeds: Sequence[int]) -> np.ndarray:
    """(len(seeds),) SSE(f_e), N², of one compensator's rows in seed order; +∞ where not ok.

    A seed with no row, a fault, an error or a non-finite SSE is +∞: it ranks last.
    """
    by_seed = {r["seed"]: r for r in rows}
    out = np.full(len(seeds), np.inf)
    for i, s in enumerate(seeds):
        r = by_seed.get(s)
        v = r.get("sse_fe") if r is not None and r["status"] == "ok" else None
        if v is not None and math.isfinite(float(v)):
            out[i] = float(v)
    return out


@dataclass(frozen=True)
class RatioCI:
    """A compensator's per-seed SSE(f_e) ratio to a reference: its median and 95 % CI.

    Attributes:
        median: median over the seeds of SSE(f_e) / the reference's SSE(f_e) (1).
        low, high: the bootstrap percentile 95 % confidence interval of that median
            (equal to it with one seed or when every ratio is the same).
        n: seeds in the sample (where the reference ran ok).
    """

    median: float
    low: float
    high: float
    n: int

    def text(self) -> str:
        """``0.12 [0.1, 0.15]`` (3 significant digits, ``inf`` for a majority of faults)."""
        if self.low == self.high == self.median:
            return f"{self.median:.3g}"
        return f"{self.median:.3g} [{self.low:.2g}, {self.high:.2g}]"


def ratio_ci(x: np.ndarray, ref: np.ndarray) -> RatioCI | None:
    """The paired ratio x / ref per seed (x's fault +∞), its median and bootstrap 95 % CI.

    Over the seeds where the reference is finite and positive; None when none is.
    ``scipy.stats.bootstrap`` (percentile method: with faults at +∞ the BCa
    interval's jackknife is undefined), :data:`BOOTSTRAP_RESAMPLES` resamples,
    ``rng`` seeded 0 so the leaderboard is reproducible.
    """
    from scipy import stats

    keep = np.isfinite(ref) & (ref > 0)
    r = x[keep] / ref[keep]
    if not len(r):
        return None
    med = float(np.median(r))
    if len(r) < 2 or np.all(r == r[0]):
        return RatioCI(med, med, med, len(r))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "degenerate" when most resamples are equal
        res = stats.bootstrap((r,), np.median, n_resamples=BOOTSTRAP_RESAMPLES,
                              method="percentile", confidence_level=0.95, vectorized=True,
                              rng=np.random.default_rng(0))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    lo, hi = (med if math.isnan(lo) else lo), (med if math.isnan(hi) else hi)
    return RatioCI(med, min(lo, med), max(hi, med), len(r))


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (Holm 1979), in the input's order.

    Sorted ascending, p₍ᵢ₎ becomes max over j ≤ i of min(1, (m − j + 1) p₍ⱼ₎);
    rejecting where the adjusted p ≤ α controls the family-wise error at α.
    """
    m = len(p)
    order = sorted(range(m), key=lambda i: p[i])
    out = [1.0] * m
    run = 0.0
    for rank, i in enumerate(order):
        run = max(run, min(1.0, (m - rank) * float(p[i])))
        out[i] = run
    return out


def _signed_rank_p(x: np.ndarray, y: np.ndarray) -> float:
    """Two-sided paired Wilcoxon signed-rank p of x against y (+∞ allowed); 1 if all equal.

    +∞ (a fault) is replaced by 3M + 1 with M the largest finite |value|: a
    fault-vs-ok difference then exceeds every ok-vs-ok one, which is all the
    test reads of it (ranks of |d| and signs), and two faults tie (d = 0).
    """
    from scipy import stats

    both = np.concatenate([x, y])
    finite = both[np.isfinite(both)]
    big = 3.0 * (float(np.max(np.abs(finite))) if len(finite) else 1.0) + 1.0
    xs, ys = np.where(np.isfinite(x), x, big), np.where(np.isfinite(y), y, big)
    if np.all(xs == ys):
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "sample size too small for normal approximation"
        return float(stats.wilcoxon(xs, ys).pvalue)


@dataclass(frozen=True)
class CellVerdict:
    """Which compensator of a cell is best, or which tie.

    Attributes:
        winner: least median SSE(f_e) (faults +∞), or None (no compensator).
        separated: True when every Holm-adjusted p of the winner against another
            compensator is ≤ :data:`ALPHA` (the winner is "best").
        tied: the winner and every compensator it is not separated from (rank order).
        p_holm: compensator → Holm-adjusted p against the winner.
    """

    winner: str | None
    separated: bool
    tied: list[str]
    p_holm: dict[str, float]

    def text(self) -> str:
        """The winner's name, ``tie: a, b`` or ``—``."""
        if self.winner is None:
            return "—"
        if self.separated:
            return self.winner
        return "tie: " + ", ".join(self.tied)


def verdict(score: dict[str, np.ndarray], order: Sequence[str]) -> CellVerdict:
    """The cell's verdict from each compensator's paired scores (ranked ``order``)."""
    order = [c for c in order if c in score]
    if not order or not np.isfinite(score[order[0]]).any():
        return CellVerdict(None, False, [], {})
    w = order[0]
    others = order[1:]
    if not others:
        return CellVerdict(w, True, [w], {})
    adj = holm([_signed_rank_p(score[w], score[c]) for c in others])
    p = dict(zip(others, adj, strict=True))
    tied = [w] + [c for c in others if p[c] > ALPHA]
    return CellVerdict(w, len(tied) == 1, tied, p)
