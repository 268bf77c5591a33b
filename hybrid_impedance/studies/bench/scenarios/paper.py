"""``paper``: the arm config's own wall and references, unchanged."""

from __future__ import annotations

from typing import ClassVar, Literal

from ....registry import Entry
from .base import ArmFacts, ScenarioSpec, Variant

__all__ = ["ENTRY", "paper", "PaperScenario"]


class PaperScenario(ScenarioSpec):
    """The arm config as written: the paper's task on the paper's arm."""

    name: Literal["paper"] = "paper"
    summary: ClassVar[str] = "the config's own wall and references (the paper's task)"


def paper(spec: PaperScenario, arm: ArmFacts) -> list[Variant]:
    """One variant, no override."""
    return [Variant("", {})]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> paper(spec, ctx.arm)
ENTRY = Entry("paper", PaperScenario, lambda spec, ctx: paper(spec, ctx.arm))
