"""The faults the benchmark expects, with their reasons (docs/benchmark.md).

A run that ends in a fault listed here is a known limit of that compensator in that
scenario on that arm, not a regression: ``hic-bench`` exits 0 when every fault it saw
is listed (3 otherwise), and the acceptance test (``tests/test_hic_bench.py``) accepts
it. Keys are (compensator, scenario, arm) and the value names the fault's kind, all
exactly: no wildcard, so a fault on an arm nobody measured is reported, not excused.

A layered case of ``hic-bench --controller-option`` (``nn+tank``, ``time_delay+tank+guard``:
:mod:`.layers`) has a key of its own when one is listed, and otherwise inherits its
compensator's entry: the layers act on the same compensator at the same points, so a
fault the plain compensator is expected to have there is that compensator's known limit,
not the layer's (docs/passivity.md measures that the layers do not extend the ``delay``
envelope). A fault of a layered case in a cell where the plain one has no entry is
reported.
"""

from __future__ import annotations

from collections.abc import Sequence

from .layers import plain_compensator

__all__ = ["EXPECTED_FAULTS", "expected_reason", "unexpected"]

#: (compensator, scenario, arm) → (the fault's kind, or the kinds a cell's variants end in, why).
EXPECTED_FAULTS: dict[tuple[str, str, str], tuple[str | tuple[str, ...], str]] = {
    # Measured in the default run (docs/benchmark.md, 2026-12-17): every seed, at 0.27-0.36 s
    # (UR5) and 0.6-0.9 s (Panda); the same in --quick. With its on-line step off (eta
    # 1e-9) the run completes (SSE(f_e) 2243 N², no better than none), and with
    # e-modification (nu 0.1) too: the paper's plain rule is what diverges.
    ("nn", "sensing", "ur5_wall"): (
        "velocity_limit",
        "the paper's on-line backpropagation (eq 22-26, no bound) learns from an ε made of "
        "quantized encoders, unfiltered F/T noise and a Kalman acceleration; on the 6-D "
        "tasks its weights drift until a wrist joint passes its URDF velocity limit; the "
        "bounded rules (compensator.learning) keep it running"),
    ("nn", "sensing", "panda_wall"): (
        "velocity_limit",
        "as on the UR5: the paper's unbounded on-line rule on a noisy ε drives a wrist joint "
        "past its URDF velocity limit"),
    # The adaptive law's sensing faults of the 2026-12-17 run (paper arm and UR5, with its old
    # gain gamma 100 tuned on the noise-free task) are gone with the held-out tuning's
    # gamma 0.008: all 20 seeds of both cells end ok (2026-12-24), so they have no row.
    # ---- identified (h7-rehearsal). Measured in --quick, 2026-12-24, with the paper's
    # rehearsal (today's grid) and with the fair one (rehearsal.mode: fair), seed 0.
    ("identified", "payload", "ur5_wall"): (
        "velocity_limit",
        "the rehearsal holds rows before and after the payload attaches, which no one set "
        "of parameters fits; the compromise drives wrist_1 past its URDF velocity limit "
        "at 0.07 s (both rehearsal modes)"),
    ("identified", "payload", "panda_wall"): (
        "velocity_limit",
        "as on the UR5: one parameter set fitted across the payload's attachment drives "
        "panda_joint4 past its velocity limit at 0.05 s (both rehearsal modes)"),
    ("identified", "sensing", "ur5_wall"): (
        "velocity_limit",
        "the identified Coulomb columns switch on the quantized encoders' finite-difference "
        "velocity at run time; a wrist passes its velocity limit at 0.79-0.86 s (both modes)"),
    ("identified", "sensing", "panda_wall"): (
        "velocity_limit",
        "with the paper's rehearsal (the scored run's own noise): panda_joint6 passes its "
        "velocity limit at 0.30 s; with the fair rehearsal the cell ends ok"),
}

# The `delay` scenario (issue 26): measurement and actuation each 1 and 3 control samples late,
# measured with `hic-bench --quick --scenarios delay` on 2026-12-24 at the held-out gains of
# gains.yaml. The kind is the first bound each run crossed, which differs between the two
# delays of one cell, so such an entry names both kinds (exactly; never a wildcard). Every
# other cell of the scenario (none, rbf and adaptive everywhere; nn on the paper arm; the
# momentum observer at 1 sample) completes.
_DELAY = ("the observer's gain puts its estimate close to deadbeat at 1 kHz; with the loop "
          "closed 2-6 samples late it feeds back its own delayed correction and the command "
          "grows without bound within 20-80 ms (issue 26's measurement, 2-sample sensor delay)")
_TORQUE, _VELOCITY = "torque_divergence", "velocity_limit"
EXPECTED_FAULTS.update({
    # identified on the UR5 under the realistic plants (measured in --quick, 2026-12-24,
    # after the merge of the realism scenarios): the slide excites the wrist's inertias
    # little, so its identified parameters are the least certain; 3 samples of delay and a
    # 20 Hz actuator push wrist_1 just past its URDF velocity limit (3.20-3.23 rad/s
    # against 3.2) at 0.35 and 0.49 s; 1 sample and 200 Hz complete.
    ("identified", "delay", "ur5_wall"): (
        _VELOCITY, "the least-certain identified wrist parameters, closed 3 samples late, "
        "drive wrist_1 past its URDF velocity limit (0.35 s); 1 sample completes"),
    ("identified", "actuator", "ur5_wall"): (
        _VELOCITY, "with a 20 Hz actuator lag the identified inner loop drives wrist_1 just "
        "past its URDF velocity limit (0.49 s); 200 Hz completes"),
    ("time_delay", "delay", "paper"): ((_TORQUE, _VELOCITY), _DELAY),
    ("time_delay", "delay", "ur5_wall"): (_TORQUE, _DELAY),
    ("time_delay", "delay", "panda_wall"): (_TORQUE, _DELAY),
    ("momentum_observer", "delay", "paper"): ((_TORQUE, _VELOCITY),
                                              _DELAY + "; at 2 and 3 samples"),
    ("momentum_observer", "delay", "ur5_wall"): (_TORQUE, _DELAY + "; at 3 samples"),
    ("momentum_observer", "delay", "panda_wall"): (_TORQUE, _DELAY + "; at 3 samples"),
    ("disturbance_observer", "delay", "paper"): ((_TORQUE, _VELOCITY),
                                                 _DELAY + "; at 2 and 3 samples"),
    ("disturbance_observer", "delay", "ur5_wall"): ((_TORQUE, _VELOCITY), _DELAY),
    ("disturbance_observer", "delay", "panda_wall"): (_VELOCITY, _DELAY),
    ("nn", "delay", "ur5_wall"): (
        _VELOCITY, "the paper's unbounded on-line rule learns from an ε of delayed signals; "
        "on the 6-D task its Φ drives a wrist joint past its URDF velocity limit (0.2-0.4 s)"),
    ("nn", "delay", "panda_wall"): (
        (_TORQUE, _VELOCITY), "as on the UR5: the unbounded on-line rule on a delayed ε (a "
        "velocity limit at 1 sample, a torque divergence at 3, within 0.9 s)"),
})


# Re-checked under the fair rehearsal, the benchmark's default since issue 26 item 3
# (`hic-bench --quick`, seed 0, 1 s runs, 2026-12-24): every entry above fires as
# listed except five, which end ok there: nn/sensing/panda_wall, nn/delay/panda_wall,
# identified/sensing/panda_wall, identified/delay/ur5_wall and identified/actuator/ur5_wall
# (measured with the paper's rehearsal; `--rehearsal paper` still runs it, and the
# 20-seed, 3 s runs of the 6-D arms have not been re-measured under the fair one). No
# fault outside this table occurred. The 20-seed default run of the paper arm's `delay`
# scenario (fair rehearsal, 3 s) ends the observers and time-delay estimation in either
# kind from run to run, at 2 samples too (docs/benchmark.md): the paper arm's three
# `delay` entries name both kinds.

# ---- layered cases (hic-bench --controller-option). Every other layered cell inherits its
# compensator's entry (above); this fault is the layers' own, measured 2026-12-24 with
# `--scenarios delay --seeds 1 --controller-option both` (full-length runs; docs/passivity.md).
_GUARD_DELAY = (
    "the guard engages on the delayed loop's ringing and raises the force rows' damping "
    "(up to damping_max 4 x B_d); with measurement and actuation 3 samples late each the "
    "raised damping feeds back a 6-sample-old velocity and joint2 passes its velocity limit "
    "at 1.46 s, where plain nn completes; with damping_max: 1 the run completes")
EXPECTED_FAULTS.update({
    ("nn+guard", "delay", "paper"): (_VELOCITY, _GUARD_DELAY),
    ("nn+tank+guard", "delay", "paper"): (_VELOCITY, _GUARD_DELAY),
})


def expected_reason(compensator: str, scenario: str, arm: str, kind: str | None) -> str | None:
    """Why a fault of ``kind`` is expected in this cell, or None if it is not.

    ``compensator`` is a case name: a layered case's own key first, else its plain
    compensator's (:func:`.layers.plain_compensator`).
    """
    entry = EXPECTED_FAULTS.get((compensator, scenario, arm)) or \
        EXPECTED_FAULTS.get((plain_compensator(compensator), scenario, arm))
    if entry is None:
        return None
    kinds = (entry[0],) if isinstance(entry[0], str) else entry[0]
    return entry[1] if kind in kinds else None


def _kind(row: dict) -> str | None:
    fault = row.get("fault")
    return fault.get("kind") if isinstance(fault, dict) else None


def unexpected(rows: Sequence[dict]) -> list[dict]:
    """The rows that are neither ok nor an expected fault (an ``error`` is never expected)."""
    return [r for r in rows if r["status"] == "error" or (
        r["status"] == "fault" and expected_reason(r["compensator"], r["scenario"], r["arm"],
                                                   _kind(r)) is None)]
