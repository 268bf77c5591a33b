"""The network's on-line learning rules: the paper's and three bounded ones (§4.2, eq 22–26).

:class:`LearningRule` says how the weights θ follow ε on-line; :func:`leakage_gain`
is the largest stable leakage of σ-modification for a step size. Kept apart from the
network (:mod:`.network`) because a rule is a plain, validated value of the config
(``compensator.learning``) that needs nothing of the network's weights.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from ...errors import ParameterError

__all__ = ["LEARNING_RULES", "LearningRule", "Rule", "leakage_gain"]


#: The learning rules of :class:`LearningRule`.
Rule = Literal["backprop", "sigma_modification", "e_modification", "projection"]
LEARNING_RULES: tuple[str, ...] = get_args(Rule)


@dataclass(frozen=True)
class LearningRule:
    """How the network's weights θ follow ε on-line: the paper's rule or a bounded one.

    With g = −∂L/∂θ the gradient of L = ½‖ε‖² that eq 22–26 compute, c = (1 − α) η,
    and θ₀ the run's initial weights (the off-line-trained ones by default; the
    modifications pull towards, or bound around, this prior estimate instead of 0
    so that they do not unlearn the off-line fit):

    ``backprop`` (the paper, eq 22–25, the default)::

        Δθ ← α Δθ + c g;   θ ← θ + Δθ

    ``sigma_modification`` — fixed σ-modification, P. A. Ioannou and P. V.
    Kokotovic, *Adaptive Systems with Reduced Models*, Springer 1983, and
    Ioannou & Sun, *Robust Adaptive Control* (1996), §8.5.2 (with a nominal
    θ₀). Adds a leakage term to eq 22–25 (eq S1)::

        Δθ ← α Δθ + c (g − σ (θ − θ₀));   θ ← θ + Δθ

    It is gradient descent with momentum on L_σ = ½‖ε‖² + ½ σ ‖θ − θ₀‖². For a
    bounded drive ‖g‖ ≤ G the recursion (a stable linear filter when
    c σ < 2 (1 + α)) keeps ‖θ − θ₀‖ ≤ ‖θ(0) − θ₀‖·r + G · ℓ₁(h) with h the
    impulse response of (θ, Δθ) from g (:func:`leakage_gain`, which is 1/σ when
    c σ ≤ (1 − √α)²): bounded whatever ε's noise does, at the price of a bias of
    order G/σ when the network must move far from θ₀.

    ``e_modification`` — K. S. Narendra and A. M. Annaswamy, "A new adaptive
    law for robust adaptation without persistent excitation", IEEE Trans.
    Automatic Control 32(2), 1987. The leakage scales with the error, so it
    vanishes when ε does (eq S2)::

        Δθ ← α Δθ + c (g − ν ‖ε‖ (θ − θ₀));   θ ← θ + Δθ

    ``projection`` — parameter projection onto a ball, Ioannou & Sun (1996)
    §4.11.3 and §8.5.6 (discrete time: θ_k = Pr[θ_{k−1} + step]). After the
    paper's step θ is projected back onto ‖θ − θ₀‖ ≤ R, and the momentum is
    the step actually taken, so it never accumulates against the wall of the
    ball (eq S3)::

        θ' = θ + α Δθ + c g;   θ ← θ₀ + (θ' − θ₀) · min(1, R / ‖θ' − θ₀‖);
        Δθ ← θ − θ_old

    The rule applies to on-line learning (:meth:`NeuralCompensator.update`);
    off-line pattern learning (:meth:`NeuralCompensator.fit`) stays the paper's.

    Attributes:
        rule: one of :data:`LEARNING_RULES`.
        sigma: σ of ``sigma_modification`` (> 0), in units of g per unit weight.
        nu: ν of ``e_modification`` (> 0), per unit of ‖ε‖ (s²/m).
        radius: R of ``projection`` (> 0), in weight units (θ is dimensionless
            in the input layer and in m/s² in the output layer; R bounds the
            Euclidean norm of the flat vector).
    """

    rule: Rule = "backprop"
    sigma: float = 0.0
    nu: float = 0.0
    radius: float = 0.0

    def __post_init__(self):
        if self.rule not in LEARNING_RULES:
            raise ParameterError("rule", f"unknown rule '{self.rule}'; "
                                 f"use one of {', '.join(LEARNING_RULES)}")
        need = {"sigma_modification": "sigma", "e_modification": "nu",
                "projection": "radius"}.get(self.rule)
        for name in ("sigma", "nu", "radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ParameterError(name, f"must be a finite non-negative number, got {v!r}")
            if name == need and not v > 0:
                raise ParameterError(name, f"rule '{self.rule}' needs {name} > 0, got {v!r}")

    def check_leakage(self, eta: float, alpha: float) -> None:
        """Raise if σ-modification's leakage filter is itself unstable for η, α.

        Raises:
            ParameterError: (1 − α) η σ ≥ 2 (1 + α), on ``sigma``.
        """
        if self.rule == "sigma_modification":
            c = (1.0 - alpha) * eta
            if not c * self.sigma < 2.0 * (1.0 + alpha):
                raise ParameterError("sigma",
                                     f"(1 - alpha) eta sigma = {c * self.sigma:g} must be below "
                                     f"2 (1 + alpha) = {2 * (1 + alpha):g}, or the leakage "
                                     "itself diverges; lower sigma")


def leakage_gain(eta: float, alpha: float, sigma: float, tol: float = 1e-14) -> float:
    """ℓ₁ norm of the impulse response from g to θ − θ₀ under σ-modification (eq S1).

    Per component the recursion is Δθ_{k+1} = α Δθ_k + c (g_k − σ e_k),
    e_{k+1} = e_k + Δθ_{k+1}, c = (1 − α) η, e = θ − θ₀: a second-order filter
    with poles z² − (1 + α − c σ) z + α = 0. With ‖g_k‖₂ ≤ G for all k, started
    at rest from θ₀, ‖θ_k − θ₀‖₂ ≤ G · leakage_gain (Young's inequality, the
    filter acting on each component alike). Equals 1/σ when the poles are real
    and positive (c σ ≤ (1 − √α)²), since the response then never changes sign.

    Returns:
        Σ_k |h_k| (in weight units per unit of g); inf if the filter is unstable.
    """
    c = (1.0 - alpha) * eta
    b = 1.0 + alpha - c * sigma
    if b > 0 and b * b >= 4.0 * alpha:
        return 1.0 / sigma  # real positive poles: h ≥ 0, so ℓ₁(h) = Σ h = DC gain
    poles = np.roots([1.0, -b, alpha])
    rho = float(np.max(np.abs(poles)))
    if rho >= 1.0:
        return float("inf")
    n = int(np.ceil(np.log(tol) / np.log(max(rho, 1e-300)))) + 10
    e = d = 0.0
    total = 0.0
    g = 1.0
    for _ in range(max(n, 10)):
        d = alpha * d + c * (g - sigma * e)
        e = e + d
        total += abs(e)
        g = 0.0
    return total
