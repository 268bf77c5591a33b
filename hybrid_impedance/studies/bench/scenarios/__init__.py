"""The benchmark's scenarios: named transformations of an arm's case (one file each).

Each built-in is one file whose ``ENTRY`` is an entry point of the package
(group ``hybrid_impedance.scenarios``, in the issue's order: the order of
``hic-bench --list``, of the grid and of the leaderboard), registered in
:data:`~hybrid_impedance.registry.SCENARIOS` from ``hybrid_impedance.entry_points``
as a plug-in's is; :func:`variants` turns a name (or a section) and an arm into
the runs the benchmark makes.
"""

from __future__ import annotations

from typing import Any

from ....registry import SCENARIOS, ScenarioContext
from .base import PAPER_REACH, ArmFacts, ScenarioSpec, Variant, arm_facts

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
    return list(SCENARIOS.build(spec, ScenarioContext(arm)))
