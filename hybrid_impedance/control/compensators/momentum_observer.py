"""Generalized-momentum residual (De Luca & Mattone, ICRA 2003).

Source: A. De Luca, R. Mattone, "Actuator failure detection and isolation using
generalized momenta", ICRA 2003; survey and UR10e case: Mamedov & Mikhel,
Sensors 2020; open code: mikhel1984/ext_observer ``lib/momentum_observer.h``.

With p = M(q) q̇ (N·m·s) and a plant M q̈ + C q̇ + g = τ + τ_ext, ṗ = τ + τ_ext
+ Cᵀ q̇ − g (Ṁ = C + Cᵀ). The residual (n,) N·m

    r(t) = K_O ( p(t) − ∫₀ᵗ (τ + Cᵀ q̇ − g + r) ds − p(0) ),   K_O = diag(k_i) > 0,

obeys ṙ = K_O (τ_ext − r): each r_i is τ_ext,i through the first-order lag
k_i/(s + k_i) — no q̈, no M⁻¹.

Discretisation, exact per sample: over [t_{k−1}, t_k] τ is held (ZOH) and
β = Cᵀq̇ − g is integrated by the trapezoid; with y = r/K_O, ẏ = ṗ − τ − β − K_O y,
and the mean of ṗ − τ − β over the interval, δ_k = (p_k − p_{k−1})/Δ − τ_{k−1}
− (β_{k−1} + β_k)/2, taken constant inside it:

    r_k = e^{−K_O Δ} r_{k−1} + (1 − e^{−K_O Δ}) δ_k.

For a constant τ_ext this gives r_k = τ_ext (1 − e^{−K_O t_k}) exactly but for
the trapezoid's error, |Δ²/12 · β̈| at most.

Gain rule: the source sets K_O by the wanted bandwidth of the lag (larger:
faster, noisier). Ours: k_i = ω_o, default ω_o = 50 rad/s (time constant 20 ms,
20 samples at 1 kHz; the exact discretisation is stable for any K_O Δ).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .base import (
    CompensatorInput,
    CompensatorOutput,
    StepCompensator,
    as_gain,
    contact_torque,
    coriolis_gravity,
)

DEFAULT_BANDWIDTH = 50.0  # rad/s


class MomentumObserver:
    """The residual r of the generalized momentum on a model (reusable outside the loop).

    Feed it (q, q̇, τ) per sample, where τ is the torque applied over the interval
    that ends at this sample; r estimates every joint torque the model does not
    explain (τ_ext: contact, friction, model error).

    Args:
        model: the nominal model (``hybrid_impedance.robot.RobotModel``).
        gain: K_O, 1/s, scalar or (n,).
        dt: sample period, s.
    """

    def __init__(self, model, gain: float | np.ndarray = DEFAULT_BANDWIDTH,
                 dt: float = 1e-3):
        self.model = model
        self.dt = float(dt)
        self.K = as_gain(gain, model.n, "gain")
        self._decay = np.exp(-self.K * self.dt)
        self.r = np.zeros(model.n)
        self._p: np.ndarray | None = None
        self._beta = np.zeros(model.n)

    def _terms(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p, β) = (M q̇, Cᵀ q̇ − g) at (q, q̇)."""
        C, g = coriolis_gravity(self.model, q, dq)
        M = self.model.mass_matrix(q)
        return M @ dq, C.T @ dq - g

    def reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Start at the first sample: r = 0, p(0) = M(q) q̇."""
        self.r = np.zeros(self.model.n)
        self._p, self._beta = self._terms(np.asarray(q, float), np.asarray(dq, float))

    def update(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """r_k (n,) N·m after the sample (q_k, q̇_k); τ (n,) was applied over the last interval."""
        if self._p is None:
            self.reset(q, dq)
            return self.r.copy()
        p, beta = self._terms(np.asarray(q, float), np.asarray(dq, float))
        delta = (p - self._p) / self.dt - np.asarray(tau, float) - 0.5 * (beta + self._beta)
        self.r = self._decay * self.r + (1.0 - self._decay) * delta
        self._p, self._beta = p, beta
        return self.r.copy()

    def wrench_on_tool(self, J: np.ndarray, r: np.ndarray | None = None,
                       rcond: float = 1e-6) -> np.ndarray:
        """(6,) wrench F the environment applies to the tool, from τ_ext = Jᵀ F.

        F = (Jᵀ)⁺ r, J (6, n) the tool Jacobian (LOCAL_WORLD_ALIGNED, so F is in
        world axes at the tool point; the wrench of the tool on the environment,
        the project's w_e, is −F). Only the part of F in J's range is seen; on
        a redundant or singular arm the pseudo-inverse gives the least-norm one.
        Meaningful when the model is nominal and the other τ_ext terms are small.
        """
        tau_ext = self.r if r is None else np.asarray(r, float)
        return np.linalg.pinv(np.asarray(J, float).T, rcond=rcond) @ tau_ext


class MomentumObserverCompensator(StepCompensator):
    """Cancels the model error the momentum residual sees: τ_c = −r.

    The observer's input torque is τ − Jᵀ w_e (the plant's actual drive: the
    controller's torque and the measured contact), so r estimates d, the joint
    torque the estimate's M̂, Ĉ, ĝ miss, not the contact. Adding −r to the
    command makes the plant's M q̈ + C q̇ + g = τ_inner + (d − r): d is
    cancelled within the lag of K_O.

    Args:
        gain: K_O, 1/s (scalar or (n,)); default 50.
    """

    name: ClassVar[str] = "momentum_observer"

    def __init__(self, gain: float | np.ndarray = DEFAULT_BANDWIDTH):
        self.gain = gain
        self.observer: MomentumObserver | None = None
        self._contact = np.zeros(0)
        self._t = -np.inf

    def start(self, inp: CompensatorInput) -> None:
        """A fresh observer on the estimate, at the first sample."""
        self.observer = MomentumObserver(inp.model, self.gain, inp.dt)
        self.observer.reset(inp.q, inp.dq)
        self._contact = contact_torque(inp)
        self._t = inp.t

    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """τ_c = −r_k (n,), N·m."""
        if self.observer is None:
            self.start(inp)
        obs = self.observer
        assert obs is not None
        if inp.t - self._t < 0.5 * inp.dt:  # the reset's own sample: no interval yet
            return CompensatorOutput(tau=-obs.r)
        self._t = inp.t
        # the contact over the last interval: its mean by the trapezoid
        jw = contact_torque(inp)
        drive = inp.tau_prev - 0.5 * (jw + self._contact)
        self._contact = jw
        r = obs.update(inp.q, inp.dq, drive)
        return CompensatorOutput(tau=-r)
