"""The closed loop for the built-in pieces: Pinocchio and the compiled kernels only.

When the plant is our :class:`~hybrid_impedance.plants.PinocchioPlant` (RK4 or
Euler, a built-in wall, joints without continuous ones), the compensator and the
acceleration estimator are built in and the sensors ideal,
:func:`~hybrid_impedance.simulation.loop.simulate` runs this loop instead of the one
through the plant protocol: the same equations (the same kernels, in the same
order), without the protocol's records. Per control period it calls Pinocchio
for what only Pinocchio computes and three fused kernels of
:mod:`hybrid_impedance.kernels.loop` around the plant's integrator stages.
Everything else (a user's plant, environment, compensator or estimator, or
non-ideal sensors) takes the general loop, slower and otherwise the same.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..control.controller import HybridImpedanceController
from ..errors import SimulationFault
from ..kernels import loop as _kloop
from ..plants import PinocchioPlant, Plant
from .limits import JointLimits

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def compiled_loop(plant: Plant, controller: HybridImpedanceController,
                  ideal_sensors: bool) -> Callable | None:
    """The compiled loop for this plant and controller, or None when one piece is the user's."""
    est = controller.model
    if not (type(plant) is PinocchioPlant and plant.integrator in ("rk4", "euler")
            and not plant._python_env and plant.robot.flat and est.flat and ideal_sensors
            and controller._compiled is not None
            and controller._kernel_fd != (False, False)):
        return None

    def run(t: np.ndarray, R_ref: np.ndarray, ref: np.ndarray, ctrl: np.ndarray,
            eps: np.ndarray, p_tool: np.ndarray, rows: list, limits: JointLimits):
        return _run(plant, controller, t, R_ref, ref, ctrl, eps, p_tool, rows, limits)

    return run


def _run(plant: PinocchioPlant, controller: HybridImpedanceController, t: np.ndarray,
         R_ref: np.ndarray, ref: np.ndarray, ctrl: np.ndarray, eps: np.ndarray, p_tool: np.ndarray,
         rows: list, limits: JointLimits):
    """The loop; returns (the sample reached, the fault or None, the angles used per row)."""
    n, ns = plant.n, plant.n_env_states
    ny = 2 * n + ns
    dt = controller.dt
    robot, est = plant.robot, controller.model
    mp, dp, fid = robot.model, robot.data, robot.tool_id
    me, de, fe = est.model, est.data, est.tool_id
    Wp, Wc, p_plant = plant._W, controller._W, plant._p_tool
    compiled = controller._compiled
    if compiled is None:  # compiled_loop checked it
        raise RuntimeError("the compiled loop needs a built-in compensator")
    S, hp = compiled
    M, h, p_est, R_est = est.live_views()
    prepare = controller._prepare
    q, dq = plant._y[:n], plant._y[n:2 * n]       # views: the plant's state in place
    lim = limits.kernel_bounds()
    eps_view = controller._eps
    cfj, cat, ufp = pin.computeFrameJacobian, pin.computeAllTerms, pin.updateFramePlacement
    gfj, gfca = pin.getFrameJacobian, pin.getFrameClassicalAcceleration
    sense, control = _kloop.period_sense, _kloop.period_control
    advance, scheme = plant._explicit, 1 if plant.integrator == "euler" else 0
    reading = plant.reading
    tau = plant._tau
    N = len(t)
    mv = np.empty((N, ny + 8 + n))
    taus = np.empty((N, n))
    for k in range(N):
        J_plant = cfj(mp, dp, q, fid, _LWA)
        row = mv[k]
        if not sense(Wp, J_plant, p_plant, row, lim):
            fault = limits.check_state(t[k], q.copy(), dq.copy(), plant._y[2 * n:].copy())
            if fault is None:  # the kernel and JointLimits.check_state apply the same test
                raise RuntimeError("the compiled state check and JointLimits disagree")
            return k, fault, fault.values, _angles(rows)
        cat(me, de, q, dq)
        ufp(me, de, fe)
        J = gfj(me, de, fe, _LWA)
        jdq = gfca(me, de, fe, _LWA).vector.copy()
        prepare(q, R_est, R_ref[k], None)
        out = ctrl[k]
        code = control(Wc, S, hp, J, jdq, M, h, p_est, dq, ref[k], row[ny:ny + 6], out, lim,
                       taus[k], tau)
        p_tool[k] = p_est
        if k:
            eps[k - 1] = eps_view
        if code < 0:
            return (k, *_failure(code, controller, limits, t[k], out, q, dq), _angles(rows))
        step = advance(dt, J_plant, scheme)
        rows.append((reading(row), step, taus[k], None))
    return N, None, None, _angles(rows)


def _angles(rows: list) -> list:
    return [r[0].q for r in rows]


def _failure(code: int, controller: HybridImpedanceController, limits: JointLimits,
             t: float, out: np.ndarray, q: np.ndarray, dq: np.ndarray
             ) -> tuple[SimulationFault, dict]:
    """The fault of a negative code of ``period_control``, and its event's values."""
    from ..control.controller import _singular
    from .loop import _numerical_failure

    n = controller.model.n
    if code == _kloop.SINGULAR:
        fault = _numerical_failure(t, _singular(float(out[-2])), q, dq)
        return fault, fault.values
    torque_fault = limits.command(t, out[:n].copy())[2]
    if torque_fault is None:  # the kernel and limits.command apply the same test
        raise RuntimeError("the compiled torque check and JointLimits.command disagree")
    return torque_fault, dict(torque_fault.values, q=q.tolist(), dq=dq.tolist())
