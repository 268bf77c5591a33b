"""Events of a run: what happened, when, found in the run's logs.

The contact, singularity-damping and torque-saturation events are read from the
logged samples after the loop (one implementation for every loop, none of it in
the hot path); a fault stops the loop and is its last event.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..control.task import TaskSpace
from ..robot.model import RobotModel

__all__ = ["Event", "logged_events", "surface_side_event"]


@dataclass(frozen=True)
class Event:
    """Something that happened during a run.

    Attributes:
        t: time, s.
        kind: ``contact_lost``, ``contact_made``, ``surface_faces_away`` (a
            warning: the surface's normal points away from the arm's base side),
            ``singularity_damping_on``,
            ``singularity_damping_off``, ``torque_saturated`` (a saturation
            episode starts), ``torque_saturation_ended``, ``payload_attached``
            (an unmodelled payload fixed to the tool: its mass, kg, com, m,
            inertia, kg·m²; :mod:`.payload`), or a fault kind
            (``non_finite``, ``position_limit``, ``velocity_limit``,
            ``torque_limit``, ``torque_divergence``, ``numerical_failure``).
        values: context (numbers, names).
    """

    t: float
    kind: str
    values: dict = field(default_factory=dict)


def surface_side_event(robot: RobotModel, task: TaskSpace, q: np.ndarray,
                       t: float = 0.0) -> Event | None:
    """A ``surface_faces_away`` warning when the surface faces away from the arm.

    The task frame's z axis points into the surface from its origin on it; when
    the arm's shoulder (the origin of its second joint, or first on a one-joint
    arm) at configuration q lies behind the surface, the tool pushes towards
    the base (a table normal flipped to −z pushes up against a ceiling).

    Returns:
        The event, or None when the shoulder is in front of the surface.
    """
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    shoulder = data.oMi[2 if model.njoints > 2 else 1].translation.copy()
    normal = -task.R_world_task[:, 2]  # outward, towards free space
    side = float(normal @ (shoulder - task.p_world_task))
    if side >= 0.0:
        return None
    return Event(float(t), "surface_faces_away", {
        "message": f"wall.normal {np.round(normal, 4).tolist()} points away from the arm: "
                   f"its shoulder at {np.round(shoulder, 4).tolist()} m is {-side * 1e3:.1f} mm "
                   "behind the surface, so the tool pushes towards the base (e.g. up against "
                   "a ceiling); flip wall.normal if the arm stands in front of the surface",
        "shoulder": shoulder.tolist(), "distance_behind": -side})


def logged_events(t: np.ndarray, f_contact: np.ndarray, tau: np.ndarray,
                  tau_cmd: np.ndarray, damping: np.ndarray, sigma_min: np.ndarray,
                  joint_names, tau_limit: np.ndarray, kinematics) -> list[Event]:
    """The events of the first k = len(f_contact) completed samples, in time order.

    Per sample, in this order: a torque saturation episode starts
    (``torque_saturated``: the joints saturated, the command, the limit) or ends
    (``torque_saturation_ended``: its length in samples); the contact is made or
    lost (``contact_made``/``contact_lost``, from the second sample on); the
    singularity damping switches on or off (where, and the task direction that
    lost mobility).

    Args:
        t: (k,) times, s; f_contact: (k,) contact force magnitudes, N.
        tau, tau_cmd: (k, n) applied and commanded torques.
        damping, sigma_min: (k,) λ² and σ_min of the task Jacobian.
        joint_names: (n,) names; tau_limit: (n,) the saturation limit.
        kinematics: j -> (J_task (m, n), p_world_tool (3,), q (n,), axes) at sample j,
            called only where the damping switches.
    """
    k = len(f_contact)
    out: list[tuple[int, int, Event]] = []  # (sample, order within a sample, event)
    sat = np.any(tau != tau_cmd, axis=1) if k else np.zeros(0, bool)
    start = 0
    for j in _switches(sat):
        if sat[j]:
            over = np.flatnonzero(tau[j] != tau_cmd[j])
            out.append((j, 0, Event(float(t[j]), "torque_saturated", {
                "joints": [joint_names[i] for i in over],
                "tau_command": tau_cmd[j].tolist(), "limit": tau_limit.tolist()})))
            start = j
        else:
            out.append((j, 0, Event(float(t[j]), "torque_saturation_ended",
                                    {"samples": int(j - start)})))
    contact = f_contact > 0.0
    for j in (np.flatnonzero(contact[1:] != contact[:-1]) + 1).tolist():
        out.append((j, 1, Event(float(t[j]), "contact_made" if contact[j] else "contact_lost",
                                {"f_contact": float(f_contact[j])})))
    on = damping > 0
    for j in _switches(on):
        J_task, p, q, axes = kinematics(j)
        U = np.linalg.svd(J_task)[0]
        out.append((j, 2, Event(float(t[j]), "singularity_damping_on" if on[j]
                                else "singularity_damping_off",
                                {"sigma_min": float(sigma_min[j]), "q": list(map(float, q)),
                                 "p_world": list(map(float, p)),
                                 "direction": dict(zip(axes, U[:, -1].tolist()))})))
    return [e for _, _, e in sorted(out, key=lambda x: (x[0], x[1]))]


def _switches(flags: np.ndarray) -> list[int]:
    """The samples where a boolean series changes, counting a True first sample as one."""
    return np.flatnonzero(np.diff(np.concatenate([[False], flags]).astype(int))).tolist()
