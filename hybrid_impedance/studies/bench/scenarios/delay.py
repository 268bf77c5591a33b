"""``delay``: the loop's measurement and actuation delayed by whole control samples."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ....registry import Entry
from .base import ArmFacts, ScenarioSpec, Variant

__all__ = ["delay", "DelayScenario", "ENTRY", "Side"]


Side = Literal["both", "measurement", "actuation"]


class DelayScenario(ScenarioSpec):
    """The arm config's task with every measurement and every torque command late by d samples.

    One variant per d in ``values``: ``sensors.delay: d`` (every sensed signal
    the controller is given is d control samples old; the first measurement is
    held before d exist) and ``plant.actuation.delay: d`` (the torque computed
    at sample k acts at k + d; the first command before), so the loop's round
    trip is 2d samples with ``on: both`` (the default), d with ``measurement`` or
    ``actuation`` alone. Nothing else changes: with no ``sensors.acceleration``
    in the arm config, ε's acceleration comes from the causal default estimator
    (the Kalman filter; with a delayed sensor the ideal oracle is never chosen).

    Why: on a 1 kHz torque link the torque computed from the state of tick k
    acts at tick k + 1 at the earliest, more under network jitter; a
    2-sample measurement delay turns the issue-26 ranking of the compensators
    around (time-delay estimation and the momentum observer at its benchmark
    gain diverge within 30 ms on the paper's task). The robustness envelope
    reads the largest d at which a compensator completes every seed.

    Attributes:
        values: the delays, whole control samples ≥ 1 (one variant each; label ``str(d)``).
        on: which side of the loop is delayed: ``both``, ``measurement`` or ``actuation``.
    """

    name: Literal["delay"] = "delay"
    values: Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=1)] = [1, 2, 3]
    on: Side = "both"
    summary: ClassVar[str] = ("measurement and actuation delayed 1, 2, 3 control samples "
                              "each (loop delay 2, 4, 6)")


def delay(spec: DelayScenario, arm: ArmFacts) -> list[Variant]:
    """One variant per delay: the sensors' delay and the actuators' delay."""
    dt = float(arm.case.simulation.control_period)
    out = []
    for d in spec.values:
        d = int(d)
        over: dict = {}
        if spec.on in ("both", "measurement"):
            over["sensors"] = {"delay": d}
        if spec.on in ("both", "actuation"):
            over["plant"] = {"actuation": {"delay": d}}
        loop = 2 * d if spec.on == "both" else d
        out.append(Variant(str(d), over, {"delay": float(d), "loop_delay": float(loop),
                                          "delay_s": d * dt}))
    return out


#: the registry entry: factory(spec, ctx: ScenarioContext) -> delay(spec, ctx.arm)
ENTRY = Entry("delay", DelayScenario, lambda spec, ctx: delay(spec, ctx.arm))
