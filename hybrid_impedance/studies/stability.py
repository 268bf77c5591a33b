"""The stability analysis of a case: a case → the plain arguments of the core.

The core is :mod:`~hybrid_impedance.studies.margin`, on plain numbers.

See docs/stability.md.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..experiment.build import build_case
from ..plants.environments import MillsLockhorstWall
from ..schema import Case
from .margin import (
    ForceAxis,
    ImpedanceAxis,
    MillsLockhorstContact,
    StabilityMargin,
    axis_parameters,
    stability_margin,
)

__all__ = ["case_axes", "case_stability"]


def case_axes(case: Case) -> tuple[ForceAxis, ImpedanceAxis | None]:
    """The linearised axes of a case at its start posture (no network: Φ = 0).

    The first force axis is closed through the wall (its normal stiffness);
    the first impedance axis, if any, gives the impedance factor. The plant's
    mass and the gain error κ come from the plant's and the controller's
    inertia at the start posture (:func:`~hybrid_impedance.studies.margin.axis_parameters`).

    Raises:
        ConfigError: the wall is not a Mills–Lockhorst wall, or the task has no force axis.
    """
    sc = build_case(case)
    wall = sc.environment
    if not isinstance(wall, MillsLockhorstWall):
        raise ConfigError("wall", "the stability analysis needs the Mills-Lockhorst wall")
    task = sc.task
    if not task.force_axes:
        raise ConfigError("task.force_axes", "the stability analysis needs a force axis")
    q0 = np.asarray(sc.q0, float)
    J_t = task.project(sc.robot.tool_jacobian(q0))
    M = sc.robot.state(q0, np.zeros_like(q0)).M
    M_hat = sc.estimate.state(q0, np.zeros_like(q0)).M
    # the slope of the plant's friction d(q̇) at rest, viscous + coulomb / smoothing_velocity:
    # the linearisation about steady contact
    fr = case.robot.friction
    slope = np.asarray(fr.viscous, float) + np.asarray(fr.coulomb, float) \
        / fr.smoothing_velocity
    ap = axis_parameters(J_t, M, M_hat, slope)
    g = sc.gains
    force = ForceAxis(Md=float(g.Md[0]), Bd=float(g.Bd[0]), kappa=float(ap.kappa[0]),
                      mass=float(ap.mass[0]), dt=sc.dt,
                      wall=MillsLockhorstContact(wall.Ke1, wall.Ke2, wall.Be),
                      damping=float(ap.damping[0]))
    imp = None
    i = len(task.force_axes)
    if task.m > i:
        imp = ImpedanceAxis(Md=float(g.Md[i]), Bd=float(g.Bd[i]), Kd=float(g.Kd[i]),
                            kappa=float(ap.kappa[i]), dt=sc.dt)
    return force, imp


def case_stability(case: Case) -> StabilityMargin:
    """The predicted margin of a case.

    :func:`case_axes`, then :func:`~hybrid_impedance.studies.margin.stability_margin`.
    """
    return stability_margin(*case_axes(case))
