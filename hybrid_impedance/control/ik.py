"""Inverse kinematics for start poses (damped Gauss–Newton on SE(3), task axes only)."""

from __future__ import annotations

import numpy as np

from ..errors import ReachabilityError
from ..robot.model import RobotModel
from .task import TaskSpace


# A target far outside the workspace may overflow; the residual check below
# (written so that NaN fails it) reports it.
@np.errstate(all="ignore")
def solve_ik(robot: RobotModel, task: TaskSpace, p_target: np.ndarray, R_target: np.ndarray,
             q_seed: np.ndarray, *, tol: float = 1e-9, max_iter: int = 200,
             damping: float = 1e-6, what: str = "the pose") -> np.ndarray:
    """Joint positions that put the tool at the target on every task axis.

    Only the task's axes are matched (a planar arm controlled on two axes is
    not asked for the impossible); the solution stays near q_seed in the
    remaining freedom, and within the joint limits.

    Args:
        robot: arm model.
        task: task frame and axes (which components of the pose matter).
        p_target: (3,) tool position in world, m.
        R_target: (3, 3) tool orientation in world (used on rotational axes).
        q_seed: (n,) joint angles (or an (nq,) configuration): the initial guess,
            which picks the IK branch (elbow up/down).
        what: names the pose in the error message.

    Returns:
        The configuration (nq,).

    Raises:
        ReachabilityError: no solution within tolerance or within the limits.
    """
    q = np.array(robot.configuration(q_seed), dtype=float)
    err = np.inf
    for _ in range(max_iter):
        T = robot.tool_pose(q)
        e = task.error(T.translation, T.rotation, p_target, R_target)
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        J = task.project(robot.tool_jacobian(q))
        # Levenberg–Marquardt step; the damping grows with the error far from a solution.
        lam = damping + 1e-3 * (err * err)  # not err**2: OverflowError on a float
        dq = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(J)), e)
        q = robot.clip(robot.integrate(q, dq))
    if not err <= max(tol, 1e-6):
        raise ReachabilityError(
            f"cannot reach {what} p = {np.round(p_target, 4).tolist()} m on axes "
            f"{list(task.axes)} from the seed posture {np.round(q_seed, 3).tolist()} rad "
            f"(residual {err:.3g}, m and rad combined); check that it lies in the workspace")
    return q


def check_path_reachable(robot: RobotModel, task: TaskSpace, p: np.ndarray, R: np.ndarray,
                         q_start: np.ndarray, *, samples: int = 20, key: str = "the path",
                         t: np.ndarray | None = None) -> np.ndarray:
    """Check that a reference path stays in the workspace, by IK along it.

    IK is solved at ``samples`` evenly spaced points of the path and at its
    last point, each seeded with the previous solution (continuation from the
    start configuration), so the whole path is reachable on the start's IK
    branch and within the joint limits, not only its end points.

    Args:
        p: (N, 3) reference positions in world, m.
        R: (N, 3, 3) reference orientations in world.
        q_start: (n,) configuration at p[0], R[0].
        key: the config key to name in the error.
        t: (N,) sample times, s (for the message).

    Returns:
        (n,) configuration at the last point.

    Raises:
        ReachabilityError: a point of the path cannot be reached.
    """
    N = len(p)
    q = np.asarray(q_start, float)
    for k in np.unique(np.linspace(0, N - 1, min(N, samples + 1)).round().astype(int))[1:]:
        try:
            q = solve_ik(robot, task, p[k], R[k], q)
        except ReachabilityError:
            when = f"t = {t[k]:.3f} s" if t is not None else f"sample {k}"
            where = "its end" if k == N - 1 else f"{when}, {100 * k / (N - 1):.0f} % of the way"
            raise ReachabilityError(
                f"{key}: the reference path leaves the reachable workspace by {where}: "
                f"p = {np.round(p[k], 4).tolist()} m cannot be reached on axes "
                f"{list(task.axes)} (continuing the start's IK branch within the joint "
                "limits); move the end pose or the wall") from None
    return q
