"""Our own plant: Pinocchio's dynamics, our fixed-step integrator, our analytic walls.

The torque is held over the control period (zero-order hold) while the arm
and the environment's internal state are integrated together by fixed-step
fourth-order Runge–Kutta, explicit Euler, or ``imex`` (RK4's explicit part
with the stiff joints' friction implicit; :mod:`hybrid_impedance.integrators`).
Configurations of continuous joints are integrated with ``pin.integrate``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..environment import NO_FORCE, Environment
from ..errors import ParameterError
from ..integrators import (
    check_integration_step,
    flat_retract,
    imex_step,
    implicit_joints,
    linear_terms,
    manifold_retract,
    rk4_step,
)
from ..model import Friction, RobotModel
from .base import Measurement, Plant, PlantStep

__all__ = ["INTEGRATORS", "PinocchioPlant", "check_integration_step", "integrate_stacked"]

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
        integrator: ``"rk4"``, ``"euler"`` or ``"imex"``.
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
        self.nq = robot.nq  # > n with continuous joints: q is then not a vector of angles
        self.retract = flat_retract if robot.flat else manifold_retract(
            robot.nq, robot.n, lambda q, v, h: pin.integrate(robot.model, q, h * v))
        self.joint_names = tuple(robot.joint_names)
        self.n_env_states = environment.n_states
        self._penetration = getattr(environment, "penetration", None)
        self._y = np.zeros(self.nq + self.n + self.n_env_states)
        self._sensed: tuple | None = None

    # ---- the protocol

    def reset(self, q0: np.ndarray, dq0: np.ndarray) -> None:
        """Put the arm at (q0, dq0) with its environment at rest."""
        self._y = np.concatenate([self.robot.configuration(np.asarray(q0, dtype=float)),
                                  np.asarray(dq0, dtype=float),
                                  self.environment.initial_state()])
        self._sensed = None

    def sense(self) -> Measurement:
        """The sensors' reading at the current instant."""
        n, nq, y = self.n, self.nq, self._y
        q, dq, s = y[:nq], y[nq:nq + n], y[nq + n:]
        F, ds, Jl = self.contact(q, dq, s)
        self._sensed = (F, ds, Jl)  # reused by advance(): k1 of the integrator
        wrench = np.zeros(6)
        wrench[:3] = -F  # f_e: force of the end-effector on the environment
        f_n = 0.0 if F is NO_FORCE else float(np.sqrt(F @ F))
        pen = np.nan if self._penetration is None else \
            self._penetration(self.robot.data.oMf[self.robot.tool_id].translation)
        return Measurement(self.robot.angles(q), dq, wrench, Jl.T @ F, f_n, pen, s)

    def advance(self, tau: np.ndarray, dt: float) -> PlantStep:
        """Hold tau over one control period dt; the ground truth at its start."""
        n, nq, y = self.n, self.nq, self._y
        q, dq, s = y[:nq], y[nq:nq + n], y[nq + n:]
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
        n, nq = self.n, self.nq
        q, dq, s = y[:nq], y[nq:nq + n], y[nq + n:]
        F, ds, Jl = self.contact(q, dq, s)
        out = np.empty(len(y) - nq + n)  # a tangent vector: velocities, not configurations
        out[:n] = dq
        out[n:2 * n] = self.accel(q, dq, tau, F, Jl)[0]
        out[2 * n:] = ds
        return out


def _rk4(plant: PinocchioPlant, y, tau, h, k1=None):
    return rk4_step(lambda x: plant.derivative(x, tau), y, h, plant.retract, k1)


def _euler(plant: PinocchioPlant, y, tau, h, k1=None):
    return plant.retract(y, h, plant.derivative(y, tau) if k1 is None else k1)


def _imex(plant: PinocchioPlant, y, tau, h, k1=None):
    # integrators.imex_step (ARS(3,4,3)), the friction implicit on the joints that
    # implicit_joints picks at the first step (the start posture)
    split = plant.__dict__.get("_split")
    if split is None or split[0] != h:
        split = plant.__dict__["_split"] = _split_plants(plant, y, h)
    _, free, law = split
    if free is None:  # no stiff joint: RK4 exactly
        return _rk4(plant, y, tau, h, k1)
    return imex_step(lambda x: free.derivative(x, tau), y, h, plant.nq, plant.n,
                     plant.robot.mass_matrix, law, plant.retract)


def _split_plants(plant: PinocchioPlant, y, h):
    """(h, the plant without the stiff joints' friction, their friction law)."""
    robot, fr = plant.robot, plant.friction
    q = y[:plant.nq]
    names = list(robot.joint_names) if len(robot.joint_names) == plant.n \
        else [f"q_{k + 1}" for k in range(plant.n)]
    mask = implicit_joints(robot.mass_matrix(q), linear_terms(robot, fr, q, plant.environment),
                           names, h)
    if not mask.any():
        return h, None, None
    keep = (~mask).astype(float)
    b, c = np.broadcast_to(fr.viscous, (plant.n,)), np.broadcast_to(fr.coulomb, (plant.n,))
    free = PinocchioPlant(robot, Friction(b * keep, c * keep, fr.smoothing_velocity),
                          plant.environment)
    law = Friction(b * mask, c * mask, fr.smoothing_velocity).torque_and_slope
    return h, free, law


INTEGRATORS = {"rk4": _rk4, "euler": _euler, "imex": _imex}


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
