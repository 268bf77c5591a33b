"""``force_integral``: integral action on the force error in the force subspace, no model.

A control, not a model-error compensator: it shows how much of a compensator's
gain on the force task is what any integral action on the force error gives.
It knows nothing of the arm (no M̂, no ε, no regressor); Φ is zero on the
impedance axes.

On each force axis j (eq 11's force subspace, M_d ẍ + B_d ẋ = f_d − f_e) the
integral of the measured force error joins the law as a force:

    I_j,k = clip(I_j,k−1 + Δ (f_d,j,k − f_e,j,k), −L / K_I, L / K_I),
    Φ_j,k = (K_I / M_d,j) I_j,k                                  (m/s², rad/s²),

so that with an exact inner loop the force axis obeys
M_d ẍ + B_d ẋ = (f_d − f_e) + K_I ∫ (f_d − f_e) dt: a PI force law in the
impedance form (the integral force control of Volpe & Khosla, "A theoretical
and experimental investigation of explicit force control strategies for
manipulators", IEEE TAC 38(11), 1993, whose analysis finds integral force
control the robust choice against unmodelled dynamics). Anti-windup by clamping
the state: the integral force is bounded by L (``limit``, N or N·m), so free
flight before contact or a lost contact cannot wind it up further than L.

Gain rule (ours, from the force axis on a spring wall f_e = K_e x with the
inner loop exact): the characteristic polynomial of that axis is
M_d s³ + B_d s² + K_e s + K_e K_I, which Routh–Hurwitz makes stable exactly when
K_I < B_d / M_d, whatever the wall's stiffness K_e. So K_I = ``fraction`` ·
B_d / M_d per force axis, default fraction 0.5 (a gain margin of 2 on K_I; the
paper's M_d = 2.5 kg, B_d = 50 N·s/m give K_I = 10 1/s). ``gain`` given in
1/s overrides the rule on every force axis. L defaults to 50 N (five times the
paper's 10 N set point).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...errors import ParameterError
from ...kernels import integral as _ki
from ...kernels.compensators import KIND_FORCE_INTEGRAL
from .base import CompensatorInput, CompensatorOutput, CompileContext, CompiledForm, StepCompensator

__all__ = ["ForceIntegral"]


class ForceIntegral(StepCompensator):
    """Φ_f = (K_I / M_d) ∫ (f_d − f_e) dt on force axes (clamped at L), Φ = 0 elsewhere.

    Args:
        fraction: K_I = fraction · B_d / M_d per force axis (the gain rule), 0 < fraction < 1.
        gain: K_I in 1/s on every force axis instead of the rule, or None.
        limit: L, the bound of the integral force K_I |I|, N (N·m on rotational axes).
    """

    name: ClassVar[str] = "force_integral"

    def __init__(self, fraction: float = 0.5, gain: float | None = None, limit: float = 50.0):
        if not 0 < fraction < 1:
            raise ParameterError("fraction", f"needs 0 < fraction < 1 (the Routh bound is "
                                 f"1), got {fraction:g}")
        if gain is not None and not gain > 0:
            raise ParameterError("gain", f"must be positive, got {gain:g}")
        if not limit > 0:
            raise ParameterError("limit", f"must be positive, got {limit:g}")
        self.fraction, self.gain, self.limit = float(fraction), gain, float(limit)
        self.integral = np.zeros(0)
        self._KI = np.zeros(0)
        self._t = -np.inf

    def gains(self, inp: CompensatorInput) -> np.ndarray:
        """K_I (m,), 1/s: the rule's on force axes (or ``gain``), 0 on impedance axes."""
        return self._gains(inp.Md, inp.Bd, inp.force_mask)

    def _gains(self, Md, Bd, force_mask) -> np.ndarray:
        k = np.full(len(Md), float(self.gain)) if self.gain is not None \
            else self.fraction * np.asarray(Bd, float) / np.asarray(Md, float)
        return np.where(force_mask, k, 0.0)

    def _bound(self, KI: np.ndarray) -> np.ndarray:
        """L / K_I per axis (0 where K_I = 0), N·s: the clamp of the integral."""
        return np.divide(self.limit, KI, out=np.zeros_like(KI), where=KI > 0)

    def compiled(self, ctx: CompileContext) -> CompiledForm | None:
        """:func:`~hybrid_impedance.kernels.integral.force_integral_step`, I = 0.

        Parameters (:data:`~hybrid_impedance.kernels.integral.FORCE_INTEGRAL_PARAMS`):
        K_I, L / K_I and M_d, computed here by the Python step's own expressions. None
        (the Python step, which refuses it) when a force axis has K_I = 0.
        """
        KI = self._gains(ctx.Md, ctx.Bd, ctx.force_mask)
        if np.any(np.asarray(ctx.force_mask, bool) & ~(KI > 0)):
            return None
        params = np.zeros(_ki.FORCE_INTEGRAL_PARAMS.size(0, ctx.m))
        p = _ki.FORCE_INTEGRAL_PARAMS.views(params, 0, ctx.m)
        p["KI"][:], p["bound"][:], p["Md"][:] = KI, self._bound(KI), np.asarray(ctx.Md, float)
        return CompiledForm(KIND_FORCE_INTEGRAL, np.zeros(_ki.FORCE_INTEGRAL.size(0, ctx.m)),
                            params)

    def start(self, inp: CompensatorInput) -> None:
        """I = 0 at the first sample."""
        self._KI = self.gains(inp)
        if np.any(inp.force_mask & ~(self._KI > 0)):
            raise ParameterError("fraction", "a force axis has B_d = 0: the gain rule gives "
                                 "K_I = 0 (give compensator.gain)")
        self.integral = np.zeros(len(inp.Md))
        self._t = -np.inf

    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """Integrate this sample's force error, then Φ."""
        if not self._KI.size:
            self.start(inp)
        if inp.t - self._t >= 0.5 * inp.dt:  # once per sample
            err = np.where(inp.force_mask, np.asarray(inp.f_d, float) - inp.f_e, 0.0)
            bound = self._bound(self._KI)
            self.integral = np.clip(self.integral + inp.dt * err, -bound, bound)
            self._t = inp.t
        return CompensatorOutput(phi=self._KI * self.integral / np.asarray(inp.Md, float))

    def reset(self, x_t0: np.ndarray) -> None:
        """A new run: the integral starts again at zero."""
        super().reset(x_t0)
        self._KI = np.zeros(0)
