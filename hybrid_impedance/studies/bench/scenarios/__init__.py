"""The benchmark's scenarios: named transformations of an arm's case (one file each).

The built-ins are registered in :data:`~hybrid_impedance.registry.SCENARIOS`
here, in the issue's order (the order of ``hic-bench --list``, of the grid and
of the leaderboard); :func:`variants` turns a name (or a section) and an arm into the
runs the benchmark makes.
"""

from __future__ import annotations

from typing import Any

from ....registry import SCENARIOS
from . import (
    actuator,
    curved,
    delay,
    friction,
    inclined,
    offset,
    paper,
    payload,
    rate,
    recontact,
    sensing,
    stiffness,
    torque_noise,
)
from .base import PAPER_REACH, ArmFacts, ScenarioSpec, Variant, arm_facts

for _module in (paper, stiffness, offset, inclined, curved, friction, payload, recontact,
                sensing, delay, actuator, torque_noise, rate):  # issue 26's realism last
    SCENARIOS.register(_module.ENTRY)

__all__ = ["PAPER_REACH", "ArmFacts", "ScenarioSpec", "Variant", "arm_facts", "scenario_spec",
           "variants"]


def scenario_spec(value: Any) -> ScenarioSpec:
    """A scenario's validated section from its name or a mapping (``{name: ..., options}``).

    Raises:
        UnknownChoiceError: an unknown name (lists the registered ones).
        ValueError: the section's own validation error (a ``SectionError``).
    """
    return SCENARIOS.validate({"name": value} if isinstance(value, str) else value)


def variants(spec: ScenarioSpec | str, arm: ArmFacts) -> list[Variant]:
    """The variants a scenario makes of an arm (its factory's output)."""
    spec = scenario_spec(spec) if not isinstance(spec, ScenarioSpec) else spec
    return list(SCENARIOS.build(spec, arm))
