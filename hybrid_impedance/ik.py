"""Inverse kinematics for start poses (damped Gauss–Newton on SE(3), task axes only)."""

from __future__ import annotations

import numpy as np

from .errors import ReachabilityError
from .model import RobotModel
from .task import TaskSpace


def solve_ik(robot: RobotModel, task: TaskSpace, p_target: np.ndarray, R_target: np.ndarray,
             q_seed: np.ndarray, *, tol: float = 1e-9, max_iter: int = 200,
             damping: float = 1e-6) -> np.ndarray:
    """Joint positions that put the tool at the target on every task axis.

    Only the task's axes are matched (a planar arm controlled on two axes is
    not asked for the impossible); the solution stays near q_seed in the
    remaining freedom, and within the joint limits.

    Args:
        robot: arm model.
        task: task frame and axes (which components of the pose matter).
        p_target: (3,) tool position in world, m.
        R_target: (3, 3) tool orientation in world (used on rotational axes).
        q_seed: (n,) initial guess, which picks the IK branch (elbow up/down).

    Raises:
        ReachabilityError: no solution within tolerance or within the limits.
    """
    q = np.array(q_seed, dtype=float)
    lo, hi = robot.position_limits
    err = np.inf
    for _ in range(max_iter):
        T = robot.tool_pose(q)
        e = task.error(T.translation, T.rotation, p_target, R_target)
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        J = task.project(robot.tool_jacobian(q))
        # Levenberg–Marquardt step; the damping grows with the error far from a solution.
        lam = damping + 1e-3 * err**2
        dq = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(J)), e)
        q = np.clip(q + dq, lo, hi)
    if err > max(tol, 1e-6):
        raise ReachabilityError(
            f"cannot reach the pose p = {np.round(p_target, 4).tolist()} on axes "
            f"{list(task.axes)} from the seed posture {np.round(q_seed, 3).tolist()} "
            f"(residual {err:.3g}); check that it lies in the workspace")
    return q
