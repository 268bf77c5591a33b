"""Compensators: the correction Φ added to the target acceleration (eq 15).

A compensator sees the target positions x_t (the double integral of ẍ_t) and
learns from the training signal ε = ẍ_t − ẍ (eq 18, 20, 21), which equals
Ψ − Φ: the part of the model error it has not yet cancelled.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.special import expit as _expit

from .errors import ParameterError


class Compensator(ABC):
    """Produces Φ (m,), m/s² (rad/s² on rotational axes), from target positions."""

    #: Task dimension m.
    m: int

    @abstractmethod
    def reset(self, x_t0: np.ndarray) -> None:
        """Start a run with the target position x_t0 (m,)."""

    @abstractmethod
    def output(self, x_t: np.ndarray) -> np.ndarray:
        """Φ (m,) for the current target position x_t (m,)."""

    def update(self, eps: np.ndarray) -> None:
        """Learn from ε (m,), the error of the last output's control interval."""


class NoCompensator(Compensator):
    """Φ = 0: the plain hybrid impedance controller."""

    def __init__(self, m: int):
        self.m = m
        self._zero = np.zeros(m)

    def reset(self, x_t0: np.ndarray) -> None:
        """Nothing to reset."""

    def output(self, x_t: np.ndarray) -> np.ndarray:
        """Φ = 0."""
        return self._zero


@dataclass
class NetworkWeights:
    """Weights of the paper's network (Figure 4).

    Attributes:
        W1: (H, 3m) input → log-sigmoid layer.
        B1: (H,) log-sigmoid biases.
        W2: (m, H) log-sigmoid → linear output layer.
        B2: (m,) output biases.
    """

    W1: np.ndarray
    B1: np.ndarray
    W2: np.ndarray
    B2: np.ndarray

    @classmethod
    def random(cls, m: int, hidden: int, rng: np.random.Generator,
               scale: float = 0.1) -> NetworkWeights:
        """Small random weights, reproducible from rng."""
        return cls(
            W1=rng.normal(0, scale, (hidden, 3 * m)),
            B1=rng.normal(0, scale, hidden),
            W2=rng.normal(0, scale, (m, hidden)),
            B2=np.zeros(m),
        )

    def copy(self) -> NetworkWeights:
        """An independent copy of the weights."""
        return NetworkWeights(self.W1.copy(), self.B1.copy(), self.W2.copy(), self.B2.copy())

    def to_npz(self) -> bytes:
        """The weights as the bytes of an ``.npz`` file (arrays W1, B1, W2, B2)."""
        import io

        buf = io.BytesIO()
        np.savez(buf, W1=self.W1, B1=self.B1, W2=self.W2, B2=self.B2)
        return buf.getvalue()

    def save(self, path: str | os.PathLike) -> None:
        """Write the weights to an ``.npz`` file."""
        Path(path).write_bytes(self.to_npz())

    @classmethod
    def load(cls, path: str | os.PathLike, m: int | None = None,
             hidden: int | None = None) -> NetworkWeights:
        """Read weights from an ``.npz`` file, checking shapes when m/hidden are given.

        Raises:
            ParameterError: the file is missing, unreadable or of the wrong shape.
        """
        path = Path(path)
        try:
            with np.load(path) as f:
                w = cls(f["W1"], f["B1"], f["W2"], f["B2"])
        except (OSError, KeyError, ValueError) as exc:
            raise ParameterError("", f"cannot read network weights {path}: {exc}") from exc
        H, n_in = w.W1.shape
        if (m is not None and (n_in != 3 * m or w.W2.shape != (m, H) or w.B2.shape != (m,))) \
                or (hidden is not None and H != hidden) or w.B1.shape != (H,):
            raise ParameterError("", f"weights in {path} have shapes W1 {w.W1.shape}, "
                              f"W2 {w.W2.shape}; expected hidden={hidden}, m={m}")
        return w


def _logsig(z: np.ndarray) -> np.ndarray:
    """Log-sigmoid 1 / (1 + e^−z).

    scipy's expit: one ufunc that saturates to 0 and 1 without overflow warnings.
    """
    return _expit(z)


class NeuralCompensator(Compensator):
    """The paper's network: a log-sigmoid layer and a linear layer (§4.2).

    Input X = [x_t(t); x_t(t−1); x_t(t−2)] (3m,), output Φ = W2 A1 + B2 with
    A1 = logsig(W1 X + B1). After each control interval the weights follow
    backpropagation with momentum, eq 22–26, driven by ε.

    Args:
        weights: initial weights (copied).
        eta: learning rate η.
        alpha: momentum α ∈ [0, 1).
    """

    def __init__(self, weights: NetworkWeights, eta: float = 0.08, alpha: float = 0.8):
        H, n_in = weights.W1.shape
        if n_in % 3:
            raise ParameterError("", f"W1 has {n_in} inputs, not a multiple of 3")
        self.m = n_in // 3
        self.hidden = H
        self.eta = float(eta)
        self.alpha = float(alpha)
        self.initial_weights = weights.copy()
        self._load(weights)
        self._X = np.zeros(n_in)
        self._A1 = np.zeros(H)
        self._phi = np.zeros(self.m)

    def _load(self, weights: NetworkWeights) -> None:
        """Copy weights into one flat parameter vector θ with its momentum Δθ.

        ``self.w`` and ``dW1 … dB2`` are views into θ and Δθ, so eq 22–25 is one
        vector update per step instead of twelve array operations.
        """
        parts = (weights.W1, weights.B1, weights.W2, weights.B2)
        self._theta = np.concatenate([np.ravel(a) for a in parts]).astype(float)
        self._dtheta = np.zeros_like(self._theta)
        self._grad = np.zeros_like(self._theta)

        def views(flat):
            out, i = [], 0
            for a in parts:
                out.append(flat[i:i + a.size].reshape(a.shape))
                i += a.size
            return out

        self.w = NetworkWeights(*views(self._theta))
        self.dW1, self.dB1, self.dW2, self.dB2 = views(self._dtheta)
        self._gW1, self._gB1, self._gW2, self._gB2 = views(self._grad)

    def _zero_momentum(self) -> None:
        self._dtheta[:] = 0.0

    def reset(self, x_t0: np.ndarray) -> None:
        """Back to the initial weights, the delay line filled with x_t0 (m,)."""
        self._load(self.initial_weights)
        self._X = np.tile(np.asarray(x_t0, float), 3)

    def forward(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A1, Φ) for an input X (3m,) or a batch (N, 3m)."""
        w = self.w
        A1 = _logsig(X @ w.W1.T + w.B1)
        return A1, A1 @ w.W2.T + w.B2

    def output(self, x_t: np.ndarray) -> np.ndarray:
        """Φ (m,): shift x_t (m,) into the tapped delay line and run the network (§4.2)."""
        m = self.m
        X = self._X
        X[2 * m:] = X[m:2 * m]  # shift the tapped delay line: t-1 -> t-2, t -> t-1
        X[m:2 * m] = X[:m]
        X[:m] = x_t
        self._A1, self._phi = self.forward(X)
        return self._phi

    @staticmethod
    def delay_line(x_t: np.ndarray) -> np.ndarray:
        """(N, 3m) inputs X(t) = [x_t(t), x_t(t−1), x_t(t−2)] for a logged (N, m) x_t.

        The batch form of :meth:`output`'s tapped delay line after
        :meth:`reset` with x_t(0): the first samples repeat x_t(0).
        """
        prev1 = np.vstack([x_t[:1], x_t[:-1]])
        prev2 = np.vstack([x_t[:1], prev1[:-1]])
        return np.hstack([x_t, prev1, prev2])

    def update(self, eps: np.ndarray) -> None:
        """One step of eq 22–26 on the training signal ε (m,) of the last interval."""
        self._backprop(self._X, self._A1, np.asarray(eps, float))

    def _backprop(self, X: np.ndarray, A1: np.ndarray, eps: np.ndarray) -> None:
        # The error gradients −∂L/∂w of L = ½‖ε‖², written into the flat buffer
        # (D1 with W2 before this step's update):
        D1 = A1 * (1.0 - A1) * (self.w.W2.T @ eps)      # eq 26
        np.outer(D1, X, out=self._gW1)                   # D1 Xᵀ (eq 22)
        self._gB1[:] = D1                                # eq 23
        np.outer(eps, A1, out=self._gW2)                 # ε A1ᵀ (eq 24)
        self._gB2[:] = eps                               # eq 25
        # eq 22–25 at once: Δθ = α Δθ + (1 − α) η g;  θ += Δθ
        self._dtheta *= self.alpha
        self._dtheta += ((1.0 - self.alpha) * self.eta) * self._grad
        self._theta += self._dtheta

    # logsig's exp overflows harmlessly to 1/(1 + inf) = 0 for large negative
    # inputs; a diverging fit shows as non-finite weights, which callers check.
    @np.errstate(all="ignore")
    def fit(self, X: np.ndarray, target: np.ndarray, epochs: int,
            rng: np.random.Generator) -> np.ndarray:
        """Off-line pattern learning: the same rule, eq 22–26, over recorded samples.

        Each epoch visits the N samples in a random order (from rng) and, for
        each, steps with ε = target − Φ. The result becomes the initial
        weights of later runs.

        Args:
            X: (N, 3m) network inputs.
            target: (N, m) what Φ should output (Ψ; with Φ = 0 it equals ε).
            epochs: passes over the data.

        Returns:
            (epochs,) mean squared error ½‖target − Φ‖² before each epoch.
        """
        losses = np.empty(epochs)
        self._zero_momentum()
        for e in range(epochs):
            _, phi = self.forward(X)
            losses[e] = 0.5 * np.mean(np.sum((target - phi) ** 2, axis=1))
            for i in rng.permutation(len(X)):
                A1, phi_i = self.forward(X[i])
                self._backprop(X[i], A1, target[i] - phi_i)
        self._zero_momentum()
        self.initial_weights = self.w.copy()
        return losses
