"""Gain tuning for the benchmark, on held-out seeds, noisy sensors and a delay (issue 26 item 5).

Each tuned compensator's gains are chosen once, on the paper's arm
(configs/paper.yaml) under the ``sensing`` scenario (F/T noise, quantized
encoders, the Kalman acceleration estimate) with a further 1-sample
measurement delay (``sensors.delay: 1``), over seeds :data:`TUNING_SEEDS`,
which are at or above :data:`~.grid.MAX_SEEDS`: disjoint from every seed the
benchmark scores (:func:`~.grid.build_grid` refuses a benchmark seed range
that reaches them). A candidate's score is the median SSE(f_e) over those
seeds; a candidate with a seed that did not end ``ok`` is out (score +∞).

Each compensator's candidates are a product of log-spaced axes
(:class:`Axis`); after a round, every axis on which the best candidate sits at
the grid's edge grows by one value beyond it (× or ÷ the axis' step), unless
that edge is the axis' bound (:attr:`Axis.low`, :attr:`Axis.high`, with the
reason), and the new candidates run; tuning stops when the optimum is
interior on every axis, at a bound, saturated (the grown value lowered the
best median by less than :data:`SATURATION`: the gain no longer binds, and the
value before it is kept), or after :data:`MAX_ROUNDS` rounds. The record
(:class:`AxisResult`) says which and why, and goes into gains.yaml.

``benchmarks/tune_gains.py`` is the command (a thin wrapper of :func:`main`).
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError
from ...schema.config import merge, parse_config
from .grid import GAINS_FILE, MAX_SEEDS, TUNING_KEY, build_grid, load_gains

__all__ = ["ARM", "CANDIDATES", "FIXED", "MAX_ROUNDS", "OVERRIDES", "SATURATION", "SCENARIO",
           "TUNING_SEEDS",
           "Axis", "AxisResult", "Candidate", "TuneResult", "gains_yaml", "main", "tune"]

#: The tuning's arm, scenario and extra overrides (a 1-sample measurement delay).
ARM, SCENARIO = "paper", "sensing"
OVERRIDES: dict[str, Any] = {"sensors": {"delay": 1}}
#: The held-out seeds (the benchmark's are below :data:`~.grid.MAX_SEEDS`).
TUNING_SEEDS = tuple(range(MAX_SEEDS, MAX_SEEDS + 5))
#: Rounds of grid extension before tuning stops at an edge that is not a bound.
MAX_ROUNDS = 4
#: A grown value that lowers the best median by less than this fraction is saturation:
#: the gain no longer binds, and the value before it is kept (the less extreme one).
SATURATION = 0.01
#: Not tuned: none (nothing to tune), nn (the paper's own gains, η = 0.08, α = 0.8, 10
#: hidden neurons, its off-line fit), time_delay (no gain: L is the control period).
FIXED = ("none", "nn", "time_delay")


@dataclass(frozen=True)
class Axis:
    """One tuned gain: its key, starting values, step and bounds.

    Attributes:
        key: the ``compensator`` section's key.
        values: the first round's values (ascending).
        step: the factor between neighbours when the grid grows.
        low, high: the values the grid never passes (None: unbounded).
        why: why the bound is there (written into gains.yaml when the optimum sits on it).
    """

    key: str
    values: tuple[float, ...]
    step: float = 2.0
    low: float | None = None
    high: float | None = None
    why: str = ""


@dataclass(frozen=True)
class Candidate:
    """A compensator's tuning grid: its axes and the keys every candidate has."""

    fixed: dict[str, Any]
    axes: tuple[Axis, ...]

    def section(self, values: Sequence[float]) -> dict[str, Any]:
        """The ``compensator`` section of one grid point."""
        return {**self.fixed, **{a.key: float(v) for a, v in zip(self.axes, values,
                                                                 strict=True)}}


#: Observer bandwidths at most π / Δ = 3142 rad/s (the Nyquist rate of the 1 kHz
#: sampling), rounded to 3200: above it a discrete observer is beyond deadbeat.
_NYQUIST = "π / Δ ≈ 3142 rad/s, the Nyquist rate of the 1 kHz sampling: above it the " \
    "discrete observer is past deadbeat"
CANDIDATES: dict[str, Candidate] = {
    "momentum_observer": Candidate({"type": "momentum_observer"}, (
        Axis("gain", (50.0, 100.0, 200.0, 400.0, 800.0), high=3200.0, why=_NYQUIST),)),
    "disturbance_observer": Candidate({"type": "disturbance_observer"}, (
        Axis("bandwidth", (25.0, 50.0, 100.0, 200.0, 400.0), high=3200.0, why=_NYQUIST),)),
    "adaptive": Candidate({"type": "adaptive", "friction": True}, (
        Axis("gamma", (1.0, 5.0, 25.0, 125.0), step=5.0),
        Axis("gamma_f", (10.0, 100.0), step=10.0))),
    "rbf": Candidate({"type": "rbf"}, (
        Axis("rate", (400.0, 800.0, 1600.0, 3200.0)),
        Axis("phi_max", (80.0, 320.0, 1280.0), step=4.0))),
}


@dataclass
class AxisResult:
    """Where one axis' optimum ended.

    Attributes:
        key: the gain.
        tested: every value run, ascending.
        best: the chosen value.
        where: ``interior``, ``bound`` (the optimum is at the axis' bound),
            ``saturated`` (growing it gained less than :data:`SATURATION`),
            ``edge`` (at the grid's edge after :data:`MAX_ROUNDS`) or ``none_ok``
            (no candidate completed every seed; ``best`` is NaN).
        why: for every ``where`` but ``interior``, why it is there.
    """

    key: str
    tested: list[float]
    best: float
    where: str
    why: str = ""


@dataclass
class TuneResult:
    """One compensator's tuning: every candidate's score and the chosen one."""

    compensator: str
    scores: dict[tuple[float, ...], float] = field(default_factory=dict)
    failed: dict[tuple[float, ...], list[str]] = field(default_factory=dict)
    best: tuple[float, ...] | None = None
    section: dict[str, Any] = field(default_factory=dict)
    axes: list[AxisResult] = field(default_factory=list)
    rounds: int = 0


def _grow(axis: Axis, values: list[float], at: float) -> tuple[float | None, str]:
    """Where ``at`` sits on ``values`` and the value to add beyond it (None: none to add).

    Returns (None, ``interior``) strictly inside; (None, ``bound``) at the axis'
    bound; else (the next value outward, clipped to the bound, ``edge``). A
    one-value axis grows upwards.
    """
    lo, hi = values[0], values[-1]
    if lo < at < hi:
        return None, "interior"
    if at == hi:
        if axis.high is not None and at >= axis.high:
            return None, "bound"
        return (min(at * axis.step, axis.high) if axis.high is not None
                else at * axis.step), "edge"
    if axis.low is not None and at <= axis.low:
        return None, "bound"
    return (max(at / axis.step, axis.low) if axis.low is not None else at / axis.step), "edge"


Runner = Callable[[str, list[dict[str, Any]], Sequence[int]], list[list[tuple[str, Any]]]]


def run_candidates(comp: str, sections: list[dict[str, Any]], seeds: Sequence[int],
                   workers: int = 2, progress: bool = True) -> list[list[tuple[str, Any]]]:
    """Run each section on the tuning points; per section, (status, SSE(f_e)) per seed."""
    from ..sweep import run_payloads
    from .runner import run_bench_point

    payloads: list[dict[str, Any]] = []
    owner: dict[int, int] = {}
    for j, section in enumerate(sections):
        grid = build_grid([ARM], [SCENARIO], ["none", comp], len(seeds), first_seed=seeds[0],
                          gains={comp: section}, validate=False)
        for p in grid.points:
            pay = grid.payload(p)
            pay["config"] = merge(pay["config"], OVERRIDES)
            if not payloads:  # one full parse: the overrides and the section validate
                try:
                    parse_config(pay["config"], pay["base_dir"], name=pay["name"])
                except ConfigError as exc:
                    raise ConfigError("", f"tuning {comp} {section}: {exc}") from None
            pay["point"] = len(payloads)
            owner[pay["point"]] = j
            payloads.append(pay)
    out: list[list[tuple[str, Any]]] = [[] for _ in sections]

    def done(i: int, rows: list[dict]) -> None:
        row = next(r for r in rows if r["case"] == comp)
        out[owner[i]].append((row["status"], row.get("sse_fe")))

    run_payloads(payloads, fn=run_bench_point, workers=workers, on_point=done,
                 progress=progress, desc=f"tune {comp}", key="hic-tune")
    return out


def tune(comp: str, cand: Candidate, seeds: Sequence[int] = TUNING_SEEDS, *,
         runner: Runner | None = None, max_rounds: int = MAX_ROUNDS,
         workers: int = 2, progress: bool = True) -> TuneResult:
    """Tune one compensator: run its grid, grow it past edge optima, choose the least median.

    ``runner(comp, sections, seeds)`` returns, per section, (status, SSE(f_e))
    per seed (default :func:`run_candidates`; a test passes a closed form).

    When no candidate completes every seed, every axis grows downwards (less
    gain: the stable side of an observer or an adaptation law) for the rounds
    left; if none ever does, the result has no ``best`` (its axes say
    ``none_ok``) and the caller keeps the gains it had.

    Raises:
        ConfigError: ``max_rounds`` below 1.
    """
    if max_rounds < 1:
        raise ConfigError("max_rounds", f"must be at least 1, got {max_rounds}")
    run = runner or (lambda c, s, sd: run_candidates(c, s, sd, workers, progress))
    values = [sorted(a.values) for a in cand.axes]
    res = TuneResult(comp)
    where: list[str] = ["edge"] * len(cand.axes)
    saturated: dict[int, str] = {}
    for rnd in range(1, max_rounds + 1):
        todo = [v for v in itertools.product(*values) if v not in res.scores]
        outcomes = run(comp, [cand.section(v) for v in todo], seeds)
        for v, runs in zip(todo, outcomes, strict=True):
            ok = len(runs) == len(seeds) and all(st == "ok" for st, _ in runs)
            res.scores[v] = float(np.median([float(x) for _, x in runs])) if ok else math.inf
            if not ok:
                res.failed[v] = sorted({st for st, _ in runs if st != "ok"})
        res.rounds = rnd
        best = min(res.scores, key=lambda v: res.scores[v])
        if not math.isfinite(res.scores[best]):
            lower = [(i, values[i][0] / a.step) for i, a in enumerate(cand.axes)
                     if a.low is None or values[i][0] > a.low]
            if rnd == max_rounds or not lower:
                break
            for i, down in lower:
                values[i] = sorted({*values[i], max(down, cand.axes[i].low or 0.0)})
            continue
        prev = res.best
        if prev is not None and best != prev and \
                res.scores[best] > (1.0 - SATURATION) * res.scores[prev]:
            # the grown value gained less than SATURATION: the gain no longer binds
            gain = 100.0 * (1.0 - res.scores[best] / res.scores[prev])
            for i, a in enumerate(cand.axes):
                if best[i] != prev[i]:
                    saturated[i] = (f"saturated: {a.key} {best[i]:g} instead of {prev[i]:g} "
                                    f"lowered the median SSE(f_e) by {gain:.2g} % "
                                    f"(< {100 * SATURATION:g} %), so it no longer binds; "
                                    f"{prev[i]:g} kept")
            for i, a in enumerate(cand.axes):
                where[i] = "saturated" if i in saturated else _grow(a, values[i], prev[i])[1]
            break
        grown = False
        for i, a in enumerate(cand.axes):
            nxt, where[i] = _grow(a, values[i], best[i])
            if nxt is not None and rnd < max_rounds:
                values[i] = sorted({*values[i], nxt})
                grown = True
        res.best = best
        if not grown:
            break
    if res.best is None:
        res.axes = [AxisResult(a.key, values[i], math.nan, "none_ok",
                               f"no candidate completed every tuning seed in {res.rounds} "
                               "rounds; the gains file's previous value is kept")
                    for i, a in enumerate(cand.axes)]
        return res
    res.section = cand.section(res.best)
    best = res.best
    res.axes = []
    for i, a in enumerate(cand.axes):
        why = {"bound": a.why, "interior": "", "saturated": saturated.get(i, "")}.get(
            where[i], f"still at the grid's edge after {res.rounds} rounds (the limit)")
        others = [v for v in res.scores if v[i] != best[i]
                  and all(v[j] == best[j] for j in range(len(best)) if j != i)]
        if where[i] == "edge" and others and all(math.isinf(res.scores[v]) for v in others):
            why += f"; every other tested {a.key} faulted on a tuning seed"
        res.axes.append(AxisResult(a.key, values[i], float(best[i]), where[i], why))
    return res


def _label(section: dict) -> str:
    return ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                     for k, v in section.items() if k not in ("type",)) or "defaults"


def record(results: Sequence[TuneResult], seeds: Sequence[int]) -> dict[str, Any]:
    """The gains file's tuning record (:data:`~.grid.TUNING_KEY`): seeds, settings, edges."""
    return {"date": datetime.date.today().isoformat(), "arm": ARM, "scenario": SCENARIO,
            "overrides": OVERRIDES, "seeds": [int(s) for s in seeds],
            "score": "median SSE(f_e) over the seeds; a candidate with a seed not ok is out",
            "not_tuned": list(FIXED),
            "compensators": {r.compensator: {
                a.key: {"chosen": a.best, "tested": a.tested, "optimum": a.where,
                        **({"why": a.why} if a.why else {})} for a in r.axes}
                for r in results}}


def gains_yaml(gains: dict[str, dict], results: Sequence[TuneResult],
               seeds: Sequence[int]) -> str:
    """gains.yaml's text: the table of every candidate as its comment, the record, the gains."""
    import yaml

    head = [
        "# The benchmark's frozen compensator gains: per compensator name, its `compensator`",
        "# section, used unchanged on every arm, scenario, variant and seed of hic-bench.",
        f"# Written by `python benchmarks/tune_gains.py --write` on "
        f"{datetime.date.today().isoformat()}",
        f"# (hybrid_impedance/studies/bench/tune.py): each gain tuned once on the {ARM} arm, "
        "scenario",
        f"# {SCENARIO} plus sensors.delay 1, on the held-out seeds {seeds[0]}-{seeds[-1]} (the",
        f"# benchmark's seeds are below {MAX_SEEDS}), by the median SSE(f_e). `{TUNING_KEY}`",
        "# records the seeds, the settings and where each optimum sits (interior, or at a",
        "# bound and why). Not tuned: none; nn (the paper's own gains); time_delay (no gain).",
        "# A compensator not listed here (a plug-in) runs with {type: <name>}.",
        "#"]
    for r in results:
        head.append(f"# {r.compensator}: median SSE(f_e) over {len(seeds)} seeds")
        for v in sorted(r.scores):
            sec = CANDIDATES[r.compensator].section(v) if r.compensator in CANDIDATES else {}
            score = r.scores[v]
            shown = f"{score:.4g}" if math.isfinite(score) else \
                "not ok: " + ", ".join(r.failed.get(v, []))
            mark = "  <- frozen" if v == r.best else ""
            head.append(f"#   {_label(sec):<40} {shown}{mark}")
    order = [c for c in FIXED if c in gains] + [c for c in gains if c not in FIXED]
    body = yaml.safe_dump({c: gains[c] for c in order}, sort_keys=False)
    rec = yaml.safe_dump({TUNING_KEY: record(results, seeds)}, sort_keys=False)
    return "\n".join(head) + "\n" + body + rec


def main(argv: list[str] | None = None) -> int:
    """``benchmarks/tune_gains.py``: tune, print the tables, and with ``--write`` freeze them."""
    ap = argparse.ArgumentParser(description="Tune the benchmark's compensator gains on "
                                 "held-out seeds, noisy sensors and a 1-sample delay.")
    ap.add_argument("--seeds", type=int, default=len(TUNING_SEEDS),
                    help=f"held-out seeds {MAX_SEEDS}.. (default {len(TUNING_SEEDS)})")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--write", action="store_true", help="write studies/bench/gains.yaml")
    ap.add_argument("--out", type=Path, default=GAINS_FILE, help="the gains file to write")
    ap.add_argument("--only", nargs="+", choices=sorted(CANDIDATES), default=sorted(CANDIDATES))
    args = ap.parse_args(argv)
    seeds = tuple(range(MAX_SEEDS, MAX_SEEDS + args.seeds))
    t0 = time.perf_counter()
    results = [tune(c, CANDIDATES[c], seeds, workers=args.workers) for c in args.only]
    for r in results:
        print(f"{r.compensator}: {_label(r.section) if r.best else 'no candidate ok'} after "
              f"{r.rounds} round(s), "
              f"{len(r.scores)} candidates; " +
              "; ".join(f"{a.key} {a.where}" for a in r.axes))
    print(f"tuned in {time.perf_counter() - t0:.0f} s on {args.workers} workers")
    if args.write:
        gains = load_gains(args.out) if Path(args.out).exists() else load_gains()
        for r in results:
            if r.best is not None:
                gains[r.compensator] = r.section
            else:  # keep the previous section; the record says why
                for a in r.axes:
                    a.best = float(gains.get(r.compensator, {}).get(a.key, math.nan))
        tmp = Path(args.out).with_suffix(".yaml.tmp")  # a crash mid-write keeps the old file
        tmp.write_text(gains_yaml(gains, results, seeds))
        tmp.replace(args.out)
        print(f"wrote {args.out}")
    return 0
