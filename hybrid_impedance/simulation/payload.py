"""An unmodelled payload fixed to the tool mid-run (issue 19's ``payload`` scenario).

The loop of :mod:`.loop` attaches it through the plant's
:meth:`~hybrid_impedance.plants.base.Plant.attach_payload` at the first control
sample t_k ≥ ``at``, before that sample's sensing, and records a
``payload_attached`` event; the plant's ``reset`` takes it off again. The
controller is not told: its model stays the estimate it was given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..plants.base import Plant, checked_payload
from .events import Event


@dataclass(frozen=True)
class ScheduledPayload:
    """A rigid payload and when it is fixed to the tool.

    Attributes:
        at: s, ≥ 0: it is attached at the first control sample t_k ≥ at.
        mass: kg, > 0.
        com: (3,) its centre of mass in the tool frame, m.
        inertia: (3, 3) its rotational inertia about that centre of mass, tool
            axes, kg·m² (zeros: a point mass).
    """

    at: float
    mass: float
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self):
        if not (np.isfinite(self.at) and self.at >= 0):
            raise ParameterError("at", f"must be a time >= 0 s, got {self.at}")
        checked_payload(self.mass, self.com, self.inertia)

    def sample(self, t: np.ndarray) -> int:
        """The index of the first control sample of the grid t (N,) at or after :attr:`at`.

        Raises:
            ParameterError: ``at``: after the run's last control sample.
        """
        dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
        k = int(np.searchsorted(t, self.at - 1e-9 * dt))  # k dt is 1.5 within rounding
        if k >= len(t):
            raise ParameterError("at", f"{self.at:g} s is after the run's last control "
                                 f"sample ({float(t[-1]):g} s)")
        return k

    def attach(self, plant: Plant, t: float) -> Event:
        """Fix it to ``plant``'s tool; the ``payload_attached`` event at time t (s)."""
        plant.attach_payload(self.mass, self.com, self.inertia)
        return Event(float(t), "payload_attached", {
            "mass": float(self.mass), "com": np.asarray(self.com, float).tolist(),
            "inertia": np.asarray(self.inertia, float).tolist()})


def check_plant_takes(plant: Plant, payload: ScheduledPayload | None) -> None:
    """Refuse, before the run, a payload for a plant that cannot take one.

    Raises:
        ParameterError: ``payload``: the plant does not implement ``attach_payload``.
    """
    if payload is not None and not plant.takes_payload:
        raise ParameterError("payload", f"plant {type(plant).__name__} cannot take a payload "
                             "(it implements no attach_payload)")
