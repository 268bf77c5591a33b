"""``eso``: an extended-state observer per task axis (active disturbance rejection), no model.

Source: Z. Gao, "Scaling and bandwidth-parameterization based controller tuning",
ACC 2003 (the linear ESO and its bandwidth rule); J. Han, "From PID to active
disturbance rejection control", IEEE TIE 56(3), 2009.

Each task axis is taken as a double integrator driven by the commanded task
acceleration u = ẍ_t + Φ (eq 15's argument) and a lumped unknown f (what the
inner loop's model misses, f = −Ψ in the paper's terms, eq 16–17):
ẍ = u + f. The velocity ẋ is measured, so the reduced-order ESO (Gao §4) has two
states per axis, ẑ_1 ≈ ẋ and ẑ_2 ≈ f:

    ż_1 = ẑ_2 + u + β_1 (ẋ − ẑ_1),   ż_2 = β_2 (ẋ − ẑ_1),   β_1 = 2 ω_o, β_2 = ω_o²,

whose error dynamics have the double pole −ω_o (Gao's bandwidth
parameterisation). Sampled (ours): predict over the last interval with the u it
held, correct with the newest measurement,

    ν = ẋ_k − (ẑ_1 + Δ (ẑ_2 + u_k−1)),   ẑ_1 ← ẑ_1 + Δ(ẑ_2 + u_k−1) + L_1 ν,   ẑ_2 ← ẑ_2 + L_2 ν,

so that for a constant f the error ε = (ẋ − ẑ_1, f − ẑ_2) obeys ε_k = A ε_k−1,
A = [[1 − L_1, (1 − L_1) Δ], [−L_2, 1 − L_2 Δ]], whatever u (it cancels in ν);
L_1 = 1 − p², L_2 = (1 − p)²/Δ put both eigenvalues of A at p = e^{−ω_o Δ}, the
exact sampled image of the double pole −ω_o. Then Φ_k = −ẑ_2 cancels f.

Gain rule (Gao's, with our factor): ω_o = 5 × the target impedance's natural
frequency √(K_d/M_d) of the paper's impedance axes (10 rad/s), so 50 rad/s by
default on every axis (``bandwidth``).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...errors import ParameterError
from ...kernels import integral as _ki
from ...kernels.compensators import KIND_ESO
from .base import CompensatorInput, CompensatorOutput, CompileContext, CompiledForm, StepCompensator

__all__ = ["ExtendedStateObserver"]


class ExtendedStateObserver(StepCompensator):
    """Φ = −f̂ (m,), f̂ from a reduced-order linear ESO on each task axis' velocity.

    Args:
        bandwidth: ω_o, rad/s (the observer's double pole).
    """

    name: ClassVar[str] = "eso"

    def __init__(self, bandwidth: float = 50.0):
        if not bandwidth > 0:
            raise ParameterError("bandwidth", f"must be positive, got {bandwidth:g}")
        self.bandwidth = float(bandwidth)
        self.z1 = self.z2 = self._u = np.zeros(0)
        self._t = -np.inf

    def observer_gains(self, dt: float) -> tuple[float, float]:
        """(L_1, L_2) = (1 − p², (1 − p)²/Δ), p = e^{−ω_o Δ}: both eigenvalues of A at p."""
        p = np.exp(-self.bandwidth * dt)
        return 1.0 - p * p, (1.0 - p) ** 2 / dt

    def compiled(self, ctx: CompileContext) -> CompiledForm | None:
        """:func:`~hybrid_impedance.kernels.integral.eso_step` (the gains computed here)."""
        params = np.zeros(_ki.ESO_PARAMS.size(0, ctx.m))
        p = _ki.ESO_PARAMS.views(params, 0, ctx.m)
        p["L1"][:], p["L2"][:] = self.observer_gains(ctx.dt)
        return CompiledForm(KIND_ESO, np.zeros(_ki.ESO.size(0, ctx.m)), params)

    def start(self, inp: CompensatorInput) -> None:
        """ẑ_1 = the measured ẋ, ẑ_2 = 0 (no disturbance known yet)."""
        self.z1 = np.asarray(inp.dx, float).copy()
        self.z2 = np.zeros_like(self.z1)
        self._u = np.zeros_like(self.z1)
        self._t = inp.t

    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """Predict and correct the observer on this sample's ẋ, then Φ = −ẑ_2."""
        if not self.z1.size:
            self.start(inp)
        if inp.t - self._t >= 0.5 * inp.dt:  # a new sample: the last interval's update
            dt = inp.dt
            L1, L2 = self.observer_gains(dt)
            pred = self.z1 + dt * (self.z2 + self._u)
            nu = np.asarray(inp.dx, float) - pred
            self.z1 = pred + L1 * nu
            self.z2 = self.z2 + L2 * nu
            self._t = inp.t
        phi = -self.z2
        self._u = np.asarray(inp.xdd_t, float) + phi  # the command this sample holds
        return CompensatorOutput(phi=phi.copy())

    def reset(self, x_t0: np.ndarray) -> None:
        """A new run: :meth:`start` again at its first sample."""
        super().reset(x_t0)
        self.z1 = np.zeros(0)
