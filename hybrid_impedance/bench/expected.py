"""The faults the benchmark expects, with their reasons (docs/benchmark.md).

A run that ends in a fault listed here is a known limit of that compensator in that
scenario on that arm, not a regression: ``hic-bench`` exits 0 when every fault it saw
is listed (3 otherwise), and the acceptance test (``tests/test_hic_bench.py``) accepts
it. Keys are (compensator, scenario, arm); ``"*"`` matches any.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["EXPECTED_FAULTS", "expected_reason", "unexpected"]

#: (compensator, scenario, arm) → (fault kind or "*", why).
EXPECTED_FAULTS: dict[tuple[str, str, str], tuple[str, str]] = {
    # Observed with the paper scenario, 3 s runs, seeds 1-3 (per-body ±20 % error); seed 0
    # and --quick's 1 s runs end ok. Any scenario: the cause is the gains, not the surface.
    ("adaptive", "*", "panda_wall"): (
        "velocity_limit",
        "the default adaptation (gamma = 0.05, docs/compensators.md) is not tuned for the "
        "Panda's light wrist: with a per-body model error its parameter estimate drifts and "
        "joint 6 or 7 passes its URDF velocity limit (2.61 rad/s) after 1.6-1.9 s; frozen "
        "gains from benchmarks/tune_gains.py are to remove it"),
}


def expected_reason(compensator: str, scenario: str, arm: str, kind: str | None) -> str | None:
    """Why a fault of ``kind`` is expected in this cell, or None if it is not."""
    for (c, s, a), (k, why) in EXPECTED_FAULTS.items():
        if c in ("*", compensator) and s in ("*", scenario) and a in ("*", arm) \
                and k in ("*", kind):
            return why
    return None


def _kind(row: dict) -> str | None:
    fault = row.get("fault")
    return fault.get("kind") if isinstance(fault, dict) else None


def unexpected(rows: Sequence[dict]) -> list[dict]:
    """The rows that are neither ok nor an expected fault (an ``error`` is never expected)."""
    return [r for r in rows if r["status"] == "error" or (
        r["status"] == "fault" and expected_reason(r["compensator"], r["scenario"], r["arm"],
                                                   _kind(r)) is None)]
