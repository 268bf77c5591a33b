"""The ``controller`` section: the passivity layers of the hybrid law (off by default).

``controller.passivity: {type: energy_tank, ...}`` and ``controller.guard: {type:
oscillation, ...}`` are the settings dataclasses of
:mod:`hybrid_impedance.control.passivity`, validated by their annotations and
their ``__post_init__`` (an unknown ``type``, a zero or negative ``bound``: one
line at its key). The guard's band against the control period's Nyquist rate
is checked by the builder, which knows the period.
"""

from __future__ import annotations

from typing import Any, ClassVar

from pydantic import model_serializer

from ..control.passivity import EnergyTank, OscillationGuard
from .base import Spec, omit_defaults

__all__ = ["ControllerSpec"]


class ControllerSpec(Spec):
    """Layers between the outer law and the inverse dynamics (docs/passivity.md).

    Attributes:
        passivity: the energy tank (None: off).
        guard: the oscillation guard (None: off).
    """

    _key: ClassVar[str] = "controller"
    passivity: EnergyTank | None = None
    guard: OscillationGuard | None = None

    @model_serializer(mode="wrap")
    def _omit_off(self, handler: Any) -> Any:
        return omit_defaults(handler(self), self, "passivity", "guard")

    @property
    def on(self) -> bool:
        """Whether any layer is on."""
        return self.passivity is not None or self.guard is not None
