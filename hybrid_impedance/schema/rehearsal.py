"""The ``rehearsal`` section: what a compensator that learns or identifies off-line rehearses on.

A compensator whose :meth:`~hybrid_impedance.control.compensators.Compensator.rehearses`
is True (the network with ``init: offline``, ``identified``) is given the record
of one uncompensated run before its scored run. Which run:

* ``paper`` (the default): the uncompensated run of the scored point itself, same
  seed, reference, payload, stiffness and noise: the paper's procedure (§5, the
  network "trained off-line" on the run without compensation), kept bit for bit.
* ``fair``: a rehearsal every such compensator shares and that is never the scored
  run: the same plant settings (arm, model error, wall, payload, sensors, engine)
  under another reference (the slide scaled by ``motion_scale`` from the start,
  negative reverses it; the force ramp's values scaled by ``force_scale``; both
  profiles swapped between ``cycloidal`` and ``quintic`` with ``profile: swap``)
  and another seed (``seed + seed_offset``: other sensor noise).
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import model_validator

from .base import Int, KeyedValueError, Num, PosFloat, Spec

__all__ = ["Rehearsal", "SWAPPED_PROFILE"]


#: The other profile of :data:`~hybrid_impedance.schema.references.Profile` (``profile: swap``).
SWAPPED_PROFILE = {"cycloidal": "quintic", "quintic": "cycloidal"}


class Rehearsal(Spec):
    """Which uncompensated run an off-line fit or identification is given.

    Attributes:
        mode: ``paper`` (the scored point's own run) or ``fair`` (another
            reference and seed, same plant).
        motion_scale: fair: the rehearsal's slide is this fraction of the scored
            slide, from the same start (negative: the opposite direction);
            0 < |motion_scale| ≤ 2.
        force_scale: fair: the force ramp's start and end values times this.
        profile: fair: ``swap`` the motion's and the force's time profiles
            (cycloidal ↔ quintic), or keep them (``same``).
        seed_offset: fair: the rehearsal's seed is the case's plus this (≥ 1; the
            default keeps it clear of any benchmark's seeds below 100 000).
    """

    _key: ClassVar[str] = "rehearsal"
    mode: Literal["paper", "fair"] = "paper"
    motion_scale: Num = 0.6
    force_scale: PosFloat = 0.7
    profile: Literal["swap", "same"] = "swap"
    seed_offset: Int = 100_000

    @model_validator(mode="after")
    def _ranges(self) -> Rehearsal:
        if not (0 < abs(self.motion_scale) <= 2):
            raise KeyedValueError("motion_scale", f"needs 0 < |motion_scale| <= 2, got "
                                  f"{self.motion_scale:g}")
        if self.seed_offset < 1:
            raise KeyedValueError("seed_offset", f"needs >= 1 (0 would rehearse on the "
                                  f"scored run's noise), got {self.seed_offset}")
        return self

    @property
    def fair(self) -> bool:
        """Whether the rehearsal is another run than the scored one."""
        return self.mode == "fair"
