"""The interface of the per-sample compensators (issue 19), and shared helpers.

A :class:`StepCompensator` is called once per control sample k with a
:class:`CompensatorInput` (measured or estimated signals only, never the plant's
truth) and returns a :class:`CompensatorOutput`: a task acceleration Φ added to
ẍ_t (as the paper's eq 15) and/or a joint torque added to the inner loop's

    τ = J_tᵀ Λ̂ (ẍ_t + Φ − J̇_t q̇) + ĥ + Jᵀ w_e + N̂ᵀ τ_0 = M̂ q̈_cmd + ĥ + Jᵀ w_e.

Sign conventions shared by every compensator here: the plant is

    M(q) q̈ + C(q, q̇) q̇ + g(q) = τ − Jᵀ w_e + d,

w_e the wrench of the tool on the environment (so the environment pushes the
tool with −w_e) and d the joint-torque disturbance / model error a compensator
estimates; a torque output −d̂ cancels it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from ...robot import RobotModel


@dataclass
class CompensatorInput:
    """What a compensator may read at control sample k (SI units, world axes at the tool).

    Attributes:
        t, dt: time of the sample and control period, s.
        q: (nq,) measured configuration; dq: (n,) measured joint velocity, rad/s.
        tau_prev: (n,) torque applied over the last interval, N·m (zeros at k = 0).
        w_e: (6,) measured wrench of the tool on the environment (N, N·m).
        M: (n, n) the controller's M̂(q); h: (n,) its C(q, q̇) q̇ + g(q).
        J: (6, n) tool Jacobian, LOCAL_WORLD_ALIGNED.
        J_task: (m, n) task rows J_t; Jdot_dq_task: (m,) J̇_t q̇.
        eps: (m,) ε of the interval that just ended (eq 18, 20); None at k = 0.
        x, dx, e, de, f_e, f_d, xdd_t: (m,) task signals (eq 11–14).
        force_mask: (m,) True on force-controlled axes.
        Bd, Kd, Md: (m,) target impedance.
        ddq_cmd_prev: (n,) joint acceleration the inner loop commanded over the
            last interval; None at k = 0.
        model: the controller's estimate (``.model``/``.data``: Pinocchio).
    """

    t: float
    dt: float
    q: np.ndarray
    dq: np.ndarray
    tau_prev: np.ndarray
    w_e: np.ndarray
    M: np.ndarray
    h: np.ndarray
    J: np.ndarray
    J_task: np.ndarray
    Jdot_dq_task: np.ndarray
    eps: np.ndarray | None
    x: np.ndarray
    dx: np.ndarray
    e: np.ndarray
    de: np.ndarray
    f_e: np.ndarray
    f_d: np.ndarray
    xdd_t: np.ndarray
    force_mask: np.ndarray
    Bd: np.ndarray
    Kd: np.ndarray
    Md: np.ndarray
    ddq_cmd_prev: np.ndarray | None
    model: RobotModel


@dataclass
class CompensatorOutput:
    """A compensator's contribution at one sample.

    Attributes:
        phi: (m,) task acceleration added to ẍ_t (the paper's Φ), or None.
        tau: (n,) joint torque added to the command, N·m, or None.
    """

    phi: np.ndarray | None = None
    tau: np.ndarray | None = None


class StepCompensator(ABC):
    """One method per control sample: :meth:`reset` at k = 0, then :meth:`step` each sample."""

    name: ClassVar[str]

    def reset(self, inp: CompensatorInput) -> None:
        """Start a run at the first sample (default: nothing to reset)."""

    @abstractmethod
    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """The output for sample k, from this and earlier samples only."""


class NoStepCompensator(StepCompensator):
    """``none``: the plain law (no Φ, no torque)."""

    name: ClassVar[str] = "none"

    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """Nothing added."""
        return CompensatorOutput()


def coriolis_gravity(model: RobotModel, q: np.ndarray,
                     dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(C(q, q̇), g(q)) of a model, (n, n) and (n,), copies (Pinocchio on ``model.data``)."""
    C = pin.computeCoriolisMatrix(model.model, model.data, q, dq).copy()
    g = pin.computeGeneralizedGravity(model.model, model.data, q).copy()
    return C, g


def contact_torque(inp: CompensatorInput) -> np.ndarray:
    """(n,) Jᵀ w_e: the joint torque the tool's measured contact wrench loads the arm with."""
    return inp.J.T @ inp.w_e


def as_gain(value: float | np.ndarray, n: int, name: str) -> np.ndarray:
    """A positive gain as an (n,) vector (a scalar is repeated).

    Raises:
        ValueError: wrong size or a non-positive entry.
    """
    k = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(k)) or np.any(k <= 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return k
