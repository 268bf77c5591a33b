"""The paper's network (§4.2, eq 16–26) and its bounded learning rules."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import ParameterError
from ...kernels import network as _kn
from ...kernels.compensators import KIND_NETWORK
from .base import CompileContext, CompiledForm, RehearsalData, RehearsalOutcome, TargetCompensator
from .learning import LearningRule

__all__ = ["NetworkWeights", "NeuralCompensator", "OfflineFit"]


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


class NeuralCompensator(TargetCompensator):
    """The paper's network: a log-sigmoid layer and a linear layer (§4.2).

    Input X = [x_t(t); x_t(t−1); x_t(t−2)] (3m,), output Φ = W2 A1 + B2 with
    A1 = logsig(W1 X + B1). After each control interval the weights follow
    backpropagation with momentum, eq 22–26, driven by ε.

    Args:
        weights: initial weights (copied).
        eta: learning rate η.
        alpha: momentum α ∈ [0, 1).
        learning: the update rule (default: the paper's backpropagation; see
            :class:`LearningRule` for the bounded ones).
    """

    def __init__(self, weights: NetworkWeights, eta: float = 0.08, alpha: float = 0.8,
                 learning: LearningRule | None = None):
        H, n_in = weights.W1.shape
        if n_in % 3:
            raise ParameterError("", f"W1 has {n_in} inputs, not a multiple of 3")
        self.m = n_in // 3
        self.hidden = H
        self.eta = float(eta)
        self.alpha = float(alpha)
        self.learning = learning if learning is not None else LearningRule()
        self.learning.check_leakage(self.eta, self.alpha)
        self.initial_weights = weights.copy()
        #: the off-line fit a rehearsal runs (:meth:`rehearse`), or None: no rehearsal
        self.offline: OfflineFit | None = None
        self._load(weights)

    def _load(self, weights: NetworkWeights) -> None:
        """Copy weights into the kernels' flat state S (θ, Δθ, g, θ₀, X, A1, Φ).

        ``self.w``, ``dW1 … dB2`` and the private buffers are views into S, so the
        compiled kernels and the Python attributes see the same numbers.
        """
        lr = self.learning
        #: hp of :mod:`hybrid_impedance.kernels.network`: [H, m, rule, α, η, σ, ν, R],
        #: from the attributes at each reset (so a changed η or rule takes effect)
        self._hp = np.array([self.hidden, self.m, _kn.RULES[lr.rule], self.alpha, self.eta,
                             lr.sigma, lr.nu, lr.radius], dtype=float)
        parts = (weights.W1, weights.B1, weights.W2, weights.B2)
        lay = _kn.layout(self.m, self.hidden)
        self._S = S = np.zeros(lay["phi"].stop)
        self._theta, self._dtheta, self._grad, self._theta0 = (
            S[lay[k]] for k in ("theta", "dtheta", "grad", "theta0"))
        self._theta[:] = np.concatenate([np.ravel(a) for a in parts])
        self._theta0[:] = self._theta  # θ₀ of the bounded rules
        self._X, self._A1, self._phi = S[lay["X"]], S[lay["A1"]], S[lay["phi"]]

        def views(flat):
            out, i = [], 0
            for a in parts:
                out.append(flat[i:i + a.size].reshape(a.shape))
                i += a.size
            return out

        self.w = NetworkWeights(*views(self._theta))
        self.dW1, self.dB1, self.dW2, self.dB2 = views(self._dtheta)

    def reset(self, x_t0: np.ndarray) -> None:
        """Back to the initial weights, the delay line filled with x_t0 (m,)."""
        self._load(self.initial_weights)
        self._X[:] = np.tile(np.asarray(x_t0, float), 3)

    def compiled(self, ctx: CompileContext) -> CompiledForm | None:
        """The network's flat state S and parameters hp (valid until the next reset).

        The kernels of :mod:`hybrid_impedance.kernels.network` on the very arrays
        :meth:`output` and :meth:`update` use, so the compiled and the Python path
        see the same weights.
        """
        return CompiledForm(KIND_NETWORK, self._S, self._hp)

    def forward(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A1, Φ) for an input X (3m,) or a batch (N, 3m)."""
        X = np.ascontiguousarray(X, dtype=float)
        H, m = self.hidden, self.m
        if X.ndim == 1:
            A1, phi = np.empty(H), np.empty(m)
            _kn.forward(self._theta, H, m, X, A1, phi)
        else:
            A1, phi = np.empty((len(X), H)), np.empty((len(X), m))
            _kn.batch_forward(self._theta, H, m, X, A1, phi)
        return A1, phi

    def output(self, x_t: np.ndarray) -> np.ndarray:
        """Φ (m,): shift x_t (m,) into the tapped delay line and run the network (§4.2)."""
        _kn.output(self._S, self._hp, np.asarray(x_t, dtype=float))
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
        """One step of eq 22–26 (or the bounded rule) on ε (m,) of the last interval."""
        _kn.update(self._S, self._hp, np.asarray(eps, dtype=float))

    @property
    def theta(self) -> np.ndarray:
        """Flat copy of every weight θ = [W1, B1, W2, B2] (H·3m + H + m·H + m,)."""
        return self._theta.copy()

    def weight_norm(self) -> float:
        """‖θ‖₂ of all weights."""
        return float(np.linalg.norm(self._theta))

    def weight_deviation(self) -> float:
        """‖θ − θ₀‖₂: distance from the run's initial weights (what the bounded rules bound)."""
        return float(np.linalg.norm(self._theta - self._theta0))

    # logsig's exp overflows harmlessly to 1/(1 + inf) = 0 for large negative
    # inputs; a diverging fit shows as non-finite weights, which callers check.
    @np.errstate(all="ignore")
    def fit(self, X: np.ndarray, target: np.ndarray, epochs: int,
            rng: np.random.Generator) -> np.ndarray:
        """Off-line pattern learning: the paper's rule, eq 22–26, over recorded samples.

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
        X = np.ascontiguousarray(X, dtype=float)
        target = np.ascontiguousarray(target, dtype=float)
        order = np.empty((epochs, len(X)), dtype=np.int64)
        for e in range(epochs):  # the same draws, in the same order, as one per epoch
            order[e] = rng.permutation(len(X))
        losses = np.empty(epochs)
        _kn.fit(self._S, self._hp, X, target, order, losses)
        self.initial_weights = self.w.copy()
        return losses


    # ---- the off-line hooks (Compensator's): the paper's off-line fit, the saved weights

    def rehearses(self) -> bool:
        """True when an off-line fit is set (``init: offline``)."""
        return self.offline is not None

    def rehearse(self, data: RehearsalData) -> RehearsalOutcome:
        """The paper's off-line pattern learning on a rehearsal's (x_t, ε) (§5, :meth:`fit`).

        The run is uncompensated (Φ = 0), so ε = Ψ is the target; samples where
        ε or x_t is not finite (after a fault) are left out; a run with none
        left fits nothing. Non-finite weights after the fit are a failure.
        """
        if self.offline is None:
            return RehearsalOutcome()
        ok = np.all(np.isfinite(data.eps), axis=1) & np.all(np.isfinite(data.x_t), axis=1)
        losses: list[float] = []
        if ok.any():  # a rehearsal stopped by a fault at its start leaves nothing to fit
            losses = self.fit(self.delay_line(data.x_t)[ok], data.eps[ok],
                              self.offline.epochs, self.offline.rng).tolist()
        w = self.initial_weights
        if all(np.all(np.isfinite(a)) for a in (w.W1, w.B1, w.W2, w.B2)):
            return RehearsalOutcome(tuple(losses))
        first = f"{losses[0]:.4g}" if losses else "?"
        return RehearsalOutcome(tuple(losses), (
            f"the network's off-line training diverged (loss {first} in the first epoch, "
            f"{losses[-1] if losses else '?'} in the last); lower compensator.eta or "
            "compensator.init.scale"))

    def artifacts(self) -> dict[str, bytes]:
        """The run's initial (after any off-line fit) and final weights, as ``.npz`` files."""
        return {"weights_initial.npz": self.initial_weights.to_npz(),
                "weights_final.npz": self.w.to_npz()}

    def restore(self, files: Mapping[str, bytes]) -> None:
        """Start later runs from saved weights: ``weights_final.npz``, else ``weights_initial.npz``.

        Raises:
            ParameterError: neither file given, or its shapes do not match this network.
        """
        import io

        name = next((k for k in ("weights_final.npz", "weights_initial.npz") if k in files),
                    None)
        if name is None:
            raise ParameterError("", "no weights_final.npz or weights_initial.npz to restore")
        with np.load(io.BytesIO(files[name])) as f:
            w = NetworkWeights(*(np.array(f[k], float) for k in ("W1", "B1", "W2", "B2")))
        if w.W1.shape != self.initial_weights.W1.shape or w.W2.shape != \
                self.initial_weights.W2.shape:
            raise ParameterError("", f"{name} has W1 {w.W1.shape}, W2 {w.W2.shape}; this "
                                 f"network needs {self.initial_weights.W1.shape}, "
                                 f"{self.initial_weights.W2.shape}")
        self.initial_weights = w.copy()
        self._load(w)


@dataclass
class OfflineFit:
    """The paper's off-line stage of a network: ``epochs`` passes, shuffled by ``rng``.

    Attributes:
        epochs: passes over the rehearsal's samples.
        rng: the generator that drew the initial weights, continued (so the
            paper's procedure is bit for bit the earlier one).
    """

    epochs: int
    rng: np.random.Generator

