"""Our own plant: Pinocchio's dynamics, our fixed-step integrator, our analytic walls.

The torque is held over the control period (zero-order hold) while the arm
and the environment's internal state are integrated together by fixed-step
fourth-order Runge–Kutta (or explicit Euler).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..environment import NO_FORCE, Environment
from ..errors import ParameterError
from ..model import Friction, RobotModel
from .base import Measurement, Plant, PlantStep

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class PinocchioPlant(Plant):
    """The true arm with joint friction, in contact with an environment.

    Computes the right-hand side of eq 1: M q̈ = τ − C q̇ − g − d(q̇) + J_linᵀ F,
    where F is the force of the environment on the tool (= −f_e).

    Args:
        robot: the true arm.
        friction: its joint friction d(q̇).
        environment: what the tool touches.
        substeps: integration steps per control period.
        integrator: ``"rk4"`` or ``"euler"``.
    """

    def __init__(self, robot: RobotModel, friction: Friction, environment: Environment,
                 substeps: int = 1, integrator: str = "rk4"):
        if integrator not in INTEGRATORS:
            raise ParameterError("integrator", f"unknown integrator '{integrator}'; "
                                 f"valid: {', '.join(INTEGRATORS)}")
        if not (isinstance(substeps, int | np.integer) and substeps >= 1):
            raise ParameterError("substeps", f"need a whole number >= 1 of steps per period, "
                                 f"got {substeps}")
        if getattr(environment, "friction", 0.0) > 0:
            raise ParameterError("friction", "the pinocchio plant's walls are frictionless; "
                                 "surface friction needs plant.engine: mujoco")
        self.robot = robot
        self.friction = friction
        self.environment = environment
        self.substeps = int(substeps)
        self.integrator = integrator
        self.n = robot.n
        self.joint_names = tuple(robot.joint_names)
        self.n_env_states = environment.n_states
        self._penetration = getattr(environment, "penetration", None)
        self._y = np.zeros(2 * self.n + self.n_env_states)
        self._sensed: tuple | None = None

    # ---- the protocol

    def reset(self, q0: np.ndarray, dq0: np.ndarray) -> None:
        """Put the arm at (q0, dq0) with its environment at rest."""
        self._y = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float),
                                  self.environment.initial_state()])
        self._sensed = None

    def sense(self) -> Measurement:
        """The sensors' reading at the current instant."""
        n, y = self.n, self._y
        q, dq, s = y[:n], y[n:2 * n], y[2 * n:]
        F, ds, Jl = self.contact(q, dq, s)
        self._sensed = (F, ds, Jl)  # reused by advance(): k1 of the integrator
        wrench = np.zeros(6)
        wrench[:3] = -F  # f_e: force of the end-effector on the environment
        f_n = 0.0 if F is NO_FORCE else float(np.sqrt(F @ F))
        pen = np.nan if self._penetration is None else \
            self._penetration(self.robot.data.oMf[self.robot.tool_id].translation)
        return Measurement(q, dq, wrench, Jl.T @ F, f_n, pen, s)

    def advance(self, tau: np.ndarray, dt: float) -> PlantStep:
        """Hold tau over one control period dt; the ground truth at its start."""
        n, y = self.n, self._y
        q, dq, s = y[:n], y[n:2 * n], y[2 * n:]
        F, ds, Jl = self._sensed if self._sensed is not None else self.contact(q, dq, s)
        # exact q̈(t_k) under the torque applied: also the integrator's first stage
        ddq, d = self.accel(q, dq, tau, F, Jl)
        self._y = integrate_stacked(self, y, tau, dt, self.substeps, self.integrator,
                                    k1=np.concatenate([dq, ddq, ds]))
        self._sensed = None
        return PlantStep(ddq, d)

    # ---- the dynamics

    def contact(self, q, dq, s):
        """(F_world (3,), ṡ, J_lin (3, n)): the environment's force on the tool at a state.

        F is the environment's ``NO_FORCE`` when nothing touches the tool.
        """
        model, data, fid = self.robot.model, self.robot.data, self.robot.tool_id
        Jl = pin.computeFrameJacobian(model, data, q, fid, _LWA)[:3]  # also places the frame
        env = self.environment
        F, ds = env.force_and_rate(data.oMf[fid].translation,
                                   Jl @ dq if env.uses_velocity else None, s)
        return F, ds, Jl

    def accel(self, q, dq, tau, F, Jl):
        """q̈ (n,) and d(q̇) (n,) under torque tau and contact force F (eq 1)."""
        d = self.friction.torque(dq)
        tau_net = tau - d
        if F is not NO_FORCE:
            tau_net += Jl.T @ F
        return pin.aba(self.robot.model, self.robot.data, q, dq, tau_net), d

    def derivative(self, y: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ẏ for the stacked state y = [q; q̇; s] (2n + n_s,) under torque tau.

        It is :meth:`contact` then :meth:`accel`, the integrator's right-hand side.
        """
        n = self.n
        q, dq, s = y[:n], y[n:2 * n], y[2 * n:]
        F, ds, Jl = self.contact(q, dq, s)
        out = np.empty_like(y)
        out[:n] = dq
        out[n:2 * n] = self.accel(q, dq, tau, F, Jl)[0]
        out[2 * n:] = ds
        return out


def _rk4(plant: PinocchioPlant, y, tau, h, k1=None):
    f = plant.derivative
    k1 = f(y, tau) if k1 is None else k1
    k2 = f(y + (0.5 * h) * k1, tau)
    k3 = f(y + (0.5 * h) * k2, tau)
    k4 = f(y + h * k3, tau)
    return y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def _euler(plant: PinocchioPlant, y, tau, h, k1=None):
    return y + h * (plant.derivative(y, tau) if k1 is None else k1)


INTEGRATORS = {"rk4": _rk4, "euler": _euler}


def integrate_stacked(plant: PinocchioPlant, y: np.ndarray, tau: np.ndarray, dt: float,
                      substeps: int = 1, method: str = "rk4",
                      k1: np.ndarray | None = None) -> np.ndarray:
    """Advance the stacked state y = [q; q̇; s] over dt with tau held.

    In ``substeps`` fixed steps; k1 is ẏ at the start when already known.
    """
    step = INTEGRATORS[method]
    h = dt / substeps
    for _ in range(substeps):
        y = step(plant, y, tau, h, k1)
        k1 = None
    return y


#: Largest h·λ on the negative real axis for which explicit RK4 / Euler are stable.
_STABILITY_LIMIT = {"rk4": 2.785, "euler": 2.0}


def check_integration_step(robot: RobotModel, friction: Friction, q: np.ndarray, h: float,
                           integrator: str) -> None:
    """Refuse a fixed step on which the explicit integrator is unstable through friction.

    Near zero velocity the friction d(q̇) = b q̇ + f_c tanh(q̇/v_s) acts as a
    damper of slope C = diag(b + f_c/v_s); with the inertia M(q) its fastest
    mode decays at λ = the largest generalized eigenvalue of (C, M). RK4 is
    stable for h λ < 2.785 and explicit Euler for h λ < 2; beyond, a light
    distal joint chatters in a numerical limit cycle instead of sticking.
    Checked at the start posture.

    Raises:
        ParameterError: on ``h``, with the longest stable step.
    """
    slope = np.asarray(friction.viscous, float) + np.asarray(friction.coulomb, float) \
        / friction.smoothing_velocity
    slope = np.broadcast_to(slope, (robot.n,))
    if not np.any(slope > 0):
        return
    M = robot.state(q, np.zeros(robot.n)).M
    lam = float(scipy.linalg.eigh(np.diag(slope), M, eigvals_only=True)[-1])
    limit = _STABILITY_LIMIT[integrator]
    if h * lam > limit:
        raise ParameterError(
            "h", f"{h:.3g} s is too long for explicit {integrator}: near zero velocity the "
            f"plant friction (slope b + f_c/v_s) on this arm's inertia decays in "
            f"{1e3 / lam:.3g} ms, stable only for steps <= {limit / lam:.3g} s")
