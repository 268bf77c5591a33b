"""The rehearsal a compensator that learns or identifies off-line is given (``rehearsal``).

:func:`rehearsal_case` turns a scored case into the case of its rehearsal
(:class:`~hybrid_impedance.schema.rehearsal.Rehearsal`: the case itself in
``paper`` mode; another reference and seed on the same plant in ``fair``
mode), uncompensated; :func:`rehearsal_data` turns that run's logs into the
:class:`~hybrid_impedance.control.compensators.RehearsalData` the
compensator's :meth:`~hybrid_impedance.control.compensators.Compensator.rehearse`
reads. The runner (:mod:`.run`) shares one rehearsal run between every case
whose rehearsal case is the same.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.compensators import RehearsalData
from ..errors import ConfigError
from ..robot.model import RobotModel
from ..schema import Case
from ..schema.references import Line, Ramp
from ..schema.rehearsal import SWAPPED_PROFILE, Rehearsal
from ..simulation.loop import SimulationResult

__all__ = ["rehearsal_case", "rehearsal_data"]


def _profile(profile: str, reh: Rehearsal) -> str:
    return SWAPPED_PROFILE[profile] if reh.profile == "swap" else profile


def _scaled(v: Any, s: float) -> Any:
    return [s * x for x in v] if isinstance(v, list) else s * v


def rehearsal_case(case: Case) -> Case:
    """The uncompensated case whose run is ``case``'s rehearsal.

    ``paper``: ``case`` itself (its uncompensated run is shared with a
    ``none`` case of the same point). ``fair``: the same plant settings
    (arm, ``estimate``, wall, plant, sensors, payload, simulation) under the
    reference of :class:`~hybrid_impedance.schema.rehearsal.Rehearsal` and the
    seed ``seed + seed_offset``. A held pose (``motion: null``) stays held and
    an absent force stays absent.

    Raises:
        ConfigError: on ``rehearsal.mode``: fair mode with a reference that is
            not a ``Line`` / ``Ramp`` (a live object cannot be changed).
    """
    reh = case.rehearsal
    if not reh.fair:
        return case
    task, motion, force = case.task, case.task.motion, case.task.force
    if not isinstance(motion, Line | None) or not isinstance(force, Ramp | None):
        raise ConfigError("rehearsal.mode", "fair needs task.motion a line (or null) and "
                          "task.force a ramp (or null): a reference object cannot be changed")
    changes: dict[str, Any] = {}
    if motion is not None:
        p0, p1 = np.asarray(task.start.position, float), np.asarray(motion.end.position, float)
        end = motion.end.model_copy(update={
            "position": (p0 + reh.motion_scale * (p1 - p0)).tolist()})
        changes["motion"] = motion.model_copy(update={
            "end": end, "profile": _profile(motion.profile, reh)})
    if force is not None:
        changes["force"] = force.model_copy(update={
            "start": _scaled(force.start, reh.force_scale),
            "end": _scaled(force.end, reh.force_scale), "profile": _profile(force.profile, reh)})
    return case.model_copy(update={
        "name": f"{case.name}_rehearsal", "task": task.model_copy(update=changes),
        "seed": case.seed + reh.seed_offset})


def rehearsal_data(result: SimulationResult, dt: float, estimate: RobotModel | None,
                   mode: str) -> RehearsalData:
    """The record a compensator rehearses on, from an uncompensated run's logs.

    The joint signals are the measured ones where the sensors were not
    ideal (``q_meas``, ``dq_meas``), the true ones otherwise; the contact's
    joint torque is the logged ``tau_contact``.
    """
    q = result.q if result.q_meas is None else result.q_meas
    dq = result.dq if result.dq_meas is None else result.dq_meas
    return RehearsalData(dt=dt, t=result.t, q=q, dq=dq, tau=result.tau,
                         tau_contact=result.tau_contact, x_t=result.x_t, eps=result.eps,
                         estimate=estimate, mode=mode)
