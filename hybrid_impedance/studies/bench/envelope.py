"""The robustness envelope: how much delay and how slow an actuator each compensator survives.

Per arm and compensator, from the benchmark's rows (issue 26, item 2):

* its **ideal-plant median**: the median SSE(f_e), N², over the seeds of the
  ``paper`` scenario (ideal sensors and actuators) on that arm;
* a realism variant **passes** when every seed of it ended ``ok`` with
  SSE(f_e) ≤ :data:`FACTOR` × that median (each seed, not their median: a
  control engineer needs every plant of the spread to hold);
* the **largest delay**: the largest ``delay`` (samples, on measurement and on
  actuation each: the ``delay`` scenario's ``values["delay"]``) such that it
  and every smaller tested delay pass; 0 when the smallest tested one fails;
* the **lowest bandwidth**: the lowest actuator bandwidth (Hz, the
  ``actuator`` scenario's ``values["bandwidth"]``) such that it and every
  higher tested one pass; +∞ (it needs an ideal actuator) when the highest
  tested one fails.

The envelope is contiguous from the ideal plant on purpose: a pass at 3
samples after a failure at 2 is luck of the grid, not robustness. The
scenario and value names are those of the realism scenarios
(``studies/bench/scenarios/delay.py``, ``actuator.py``); a grid without them has no
envelope (None), and one without the ``paper`` scenario has no reference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["BANDWIDTH_SCENARIO", "BANDWIDTH_VALUE", "DELAY_SCENARIO", "DELAY_VALUE", "FACTOR",
           "IDEAL_SCENARIO", "Envelope", "envelope", "envelope_markdown"]

#: The ideal-plant reference scenario.
IDEAL_SCENARIO = "paper"
#: The delay scenario and the ``values`` key of its delay, samples (each side).
DELAY_SCENARIO, DELAY_VALUE = "delay", "delay"
#: The actuator scenario and the ``values`` key of its bandwidth, Hz.
BANDWIDTH_SCENARIO, BANDWIDTH_VALUE = "actuator", "bandwidth"
#: A variant passes when every seed's SSE(f_e) is within this factor of the ideal median.
FACTOR = 2.0


@dataclass(frozen=True)
class Envelope:
    """One compensator's envelope on one arm.

    Attributes:
        arm, compensator: the cell.
        ideal: the median SSE(f_e) over the ``paper`` scenario's seeds, N² (+∞
            when most of them faulted; None without that scenario).
        delays: the tested delays, samples, ascending → passed.
        bandwidths: the tested bandwidths, Hz, descending → passed.
        max_delay: the largest delay passed contiguously from 0 (0: the first
            tested fails), or None when no delay was tested or no reference.
        min_bandwidth: the lowest bandwidth passed contiguously from the top
            (+∞: the highest tested fails), Hz, or None likewise.
    """

    arm: str
    compensator: str
    ideal: float | None
    delays: dict[float, bool] = field(default_factory=dict)
    bandwidths: dict[float, bool] = field(default_factory=dict)
    max_delay: float | None = None
    min_bandwidth: float | None = None


def _value(row: dict, key: str) -> float | None:
    values = row.get("values") or {}
    v = values.get(key) if isinstance(values, dict) else None
    return float(v) if v is not None else None


def _passes(rows: Sequence[dict], limit: float) -> bool:
    return bool(rows) and all(r["status"] == "ok" and r.get("sse_fe") is not None
                              and float(r["sse_fe"]) <= limit for r in rows)


def _tested(rows: Sequence[dict], scenario: str, key: str, limit: float
            ) -> dict[float, bool]:
    by: dict[float, list[dict]] = {}
    for r in rows:
        if r["scenario"] == scenario:
            v = _value(r, key)
            if v is not None:
                by.setdefault(v, []).append(r)
    return {v: _passes(rs, limit) for v, rs in by.items()}


def envelope(rows: Sequence[dict], compensators: Sequence[str] | None = None
             ) -> list[Envelope] | None:
    """Every (arm, compensator)'s :class:`Envelope`; None when no row is a realism variant."""
    if not any(r["scenario"] in (DELAY_SCENARIO, BANDWIDTH_SCENARIO) for r in rows):
        return None
    cells: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        cells.setdefault((r["arm"], r["compensator"]), []).append(r)
    order = list(compensators or [])
    keys = sorted(cells, key=lambda k: (list(dict.fromkeys(a for a, _ in cells)).index(k[0]),
                                        order.index(k[1]) if k[1] in order else len(order)))
    out = []
    for arm, comp in keys:
        rs = cells[(arm, comp)]
        ideal_rows = [r for r in rs if r["scenario"] == IDEAL_SCENARIO]
        if not ideal_rows:
            out.append(Envelope(arm, comp, None))
            continue
        sse = [float(r["sse_fe"]) if r["status"] == "ok" and r.get("sse_fe") is not None
               else math.inf for r in ideal_rows]
        ideal = float(np.median(sse))
        limit = FACTOR * ideal
        delays = dict(sorted(_tested(rs, DELAY_SCENARIO, DELAY_VALUE, limit).items()))
        bws = dict(sorted(_tested(rs, BANDWIDTH_SCENARIO, BANDWIDTH_VALUE, limit).items(),
                          reverse=True))
        max_delay = None
        if delays and math.isfinite(ideal):
            max_delay = 0.0
            for d, ok in delays.items():
                if not ok:
                    break
                max_delay = d
        min_bw = None
        if bws and math.isfinite(ideal):
            min_bw = math.inf
            for f, ok in bws.items():
                if not ok:
                    break
                min_bw = f
        out.append(Envelope(arm, comp, ideal, delays, bws, max_delay, min_bw))
    return out


def _delay_text(e: Envelope) -> str:
    if e.max_delay is None:
        return "—"
    tested = ", ".join(f"{d:g}" for d in e.delays)
    return f"{e.max_delay:g} (tested {tested})"


def _bw_text(e: Envelope) -> str:
    if e.min_bandwidth is None:
        return "—"
    tested = ", ".join(f"{f:g}" for f in e.bandwidths)
    shown = "none passes" if math.isinf(e.min_bandwidth) else f"{e.min_bandwidth:g} Hz"
    return f"{shown} (tested {tested})"


def envelope_markdown(envelopes: Sequence[Envelope] | None) -> str:
    """The envelope's leaderboard section (empty when there is none)."""
    if not envelopes:
        return ""
    lines = ["## Robustness envelope", "",
             f"Per arm and compensator: the largest delay (control samples, on measurement "
             f"and on actuation each) and the lowest actuator bandwidth at which it completes "
             f"every seed with SSE(f_e) within {FACTOR:g}× of its own ideal-plant median (the "
             f"`{IDEAL_SCENARIO}` scenario's), contiguously from the ideal plant; delay 0: "
             "the smallest tested delay already fails; `none passes`: it needs an ideal "
             "actuator; —: not tested or no ideal reference.", ""]
    for arm in dict.fromkeys(e.arm for e in envelopes):
        lines += [f"### {arm}", "",
                  "| compensator | ideal median SSE(f_e) N² | largest delay | lowest bandwidth |",
                  "|---|---:|---:|---:|"]
        for e in envelopes:
            if e.arm == arm:
                ideal = "—" if e.ideal is None else f"{e.ideal:.3g}"
                lines.append(f"| {e.compensator} | {ideal} | {_delay_text(e)} | "
                             f"{_bw_text(e)} |")
        lines.append("")
    return "\n".join(lines)
