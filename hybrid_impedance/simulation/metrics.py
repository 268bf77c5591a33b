"""Scalar figures of merit of a run (Table 1 of the paper, and more)."""

from __future__ import annotations

import numpy as np

from ..control.task import TaskSpace
from ..robot.model import RobotModel
from .loop import SimulationResult

#: The paper's control period, s: its sums of squares are over 1 kHz samples.
PAPER_PERIOD = 1e-3


def sample_weight(r: SimulationResult) -> float:
    """Dt / 1 ms: a sum over samples times this is the paper's sum at any control period.

    Exactly 1.0 at 1 ms (every result at the paper's rate bit for bit); at 0.5 ms
    0.5, so Σ e² · dt / 1 ms is the same time integral ∫ e² dt / 1 ms at every rate.
    """
    if len(r.t) < 2:
        return 1.0
    dt = float(r.t[1] - r.t[0])
    return 1.0 if abs(dt - PAPER_PERIOD) <= 1e-12 else dt / PAPER_PERIOD


def compute_metrics(r: SimulationResult, eps_tolerance: float = 0.1) -> dict:
    """Metrics of one run, summed over every control sample.

    The sums of squares are the paper's (Table 1: over the samples of its
    1 kHz loop); at another control period dt each is weighted by dt / 1 ms
    (:func:`sample_weight`), so that they measure the same ∫ e² dt / 1 ms at
    every rate, and a run at 0.5 or 2 ms compares with the paper's numbers.

    Keys:
        sse_pos: Σ (x_d − x)² over impedance-controlled translational axes, m².
        sse_vel: Σ (ẋ_d − ẋ)² over the same axes, (m/s)².
        sse_rot: Σ ‖log(R_d Rᵀ)‖² over impedance-controlled rotational axes
            (present only when such axes exist), rad².
        sse_fe: Σ (f_e − f_d)² over force axes, N².
        max_abs_fe_error, rms_fe_error: N. max_abs_pos_error: m.
        eps_settle_time: first time after which ‖ε‖∞ stays below
            ``eps_tolerance`` (None if it never does).
        eps_final_rms: RMS of ε over the last 10 % of the run.
        damped_samples: samples at which the singularity damping was active.
        min_sigma: smallest singular value of the task Jacobian over the run.
        samples, completed: how many rows were logged, and whether the run
            reached its end (False after a fault).
        fault: ``{"kind", "t", "message"}`` of the fault that stopped the
            run, or None.
        fe_tail_min: min of the contact force f_e over force axes in the last
            25 % of the samples, N (None without force axes or samples): 0 when
            the tool lost contact there.
        fe_osc_growth: how an oscillation of f_e grows: RMS of its second
            difference Δ²f_e (which removes the slow trend of the reference)
            over the last 25 % of the samples divided by the same over the
            25 % before, each RMS plus a floor of 1 mN so that a smooth force
            (Δ² at rounding level) reads 1 (None without force axes or with
            fewer than 16 samples; > 1: growing, as a sampled loop with a root
            outside the unit circle; docs/stability.md).
        events: number of events; event_counts: ``{kind: count}``.
        torque_saturated_samples: samples on which a torque limit bound
            (the applied torque differs from the command) on any joint;
            torque_saturated_fraction: the same over ``samples``;
            torque_saturated_per_joint: (n,) counts per joint.

    And the force-control literature's figures (:func:`force_tracking_metrics`):
    ``impact_overshoot``, ``force_settling_time``, ``fe_steady_error``,
    ``rms_pos_error``, ``rms_torque``, ``contact_losses``.
    """
    force = r.force_mask
    linear = np.array([not a.startswith("r") for a in r.axes])
    imp_lin, imp_rot = ~force & linear, ~force & ~linear
    fe_err = r.f_e[:, force] - r.f_d[:, force]
    w = sample_weight(r)
    out: dict = {
        "sse_pos": float(np.sum(r.e[:, imp_lin] ** 2)) * w,
        "sse_vel": float(np.sum(r.de[:, imp_lin] ** 2)) * w,
        "sse_fe": float(np.sum(fe_err**2)) * w,
    }
    if imp_rot.any():
        out["sse_rot"] = float(np.sum(r.e[:, imp_rot] ** 2)) * w
    n = len(r)
    out["max_abs_fe_error"] = float(np.max(np.abs(fe_err))) if fe_err.size else 0.0
    out["rms_fe_error"] = float(np.sqrt(np.mean(fe_err**2))) if fe_err.size else 0.0
    out["max_abs_pos_error"] = float(np.max(np.abs(r.e[:, imp_lin]))) \
        if imp_lin.any() and len(r) else 0.0
    eps_inf = np.max(np.abs(r.eps), axis=1) if n else np.zeros(0)
    above = np.flatnonzero(~(eps_inf < eps_tolerance))
    if n == 0 or (above.size and above[-1] == n - 1):
        out["eps_settle_time"] = None
    else:
        out["eps_settle_time"] = float(r.t[above[-1] + 1]) if above.size else float(r.t[0])
    tail = r.eps[int(0.9 * n):]
    tail = tail[np.isfinite(tail)]  # a run stopped by a fault lacks its last ε
    out["eps_final_rms"] = float(np.sqrt(np.mean(tail**2))) if tail.size else None
    out["damped_samples"] = int(np.count_nonzero(r.damping > 0))
    out["min_sigma"] = float(np.min(r.sigma_min)) if n else None
    out["samples"] = n
    out["completed"] = bool(r.completed)
    f = r.fault
    out["fault"] = None if f is None else {"kind": f.kind, "t": f.time, "message": str(f)}
    f_force = r.f_e[:, force]
    f_tail = f_force[int(0.75 * n):]
    f_tail = f_tail[np.isfinite(f_tail)]
    out["fe_tail_min"] = float(np.min(f_tail)) if f_tail.size else None
    out["fe_osc_growth"] = _growth(f_force) if f_force.size and n >= 16 else None
    out["events"] = len(r.events)
    counts: dict[str, int] = {}
    for e in r.events:
        counts[e.kind] = counts.get(e.kind, 0) + 1
    out["event_counts"] = counts
    clipped = (r.tau_cmd != r.tau) if r.tau_cmd is not None else np.zeros_like(r.tau, bool)
    out["torque_saturated_samples"] = int(np.any(clipped, axis=1).sum())
    out["torque_saturated_fraction"] = out["torque_saturated_samples"] / n if n else 0.0
    out["torque_saturated_per_joint"] = clipped.sum(axis=0).astype(int).tolist()
    out.update(force_tracking_metrics(r))
    return out


def force_tracking_metrics(r: SimulationResult, band: float = 0.05,
                           tail: float = 0.1, dwell: float = 0.1) -> dict:
    """The figures force-control papers report for a contact task.

    "Contact" starts at the first sample with a positive contact force
    (``f_contact > 0``); the force error is f_e − f_d on the force axes.

    Keys:
        impact_overshoot: max over samples after first contact and over force
            axes of f_e − f_d, N (negative when the force never exceeds its
            reference; None without contact or force axes).
        force_settling_time: the first time after first contact from which
            |f_e − f_d| ≤ ``band`` · max |f_d| on every force axis for the
            rest of the run, s (None when it never settles, or without contact).
        fe_steady_error: mean |f_e − f_d| over the last ``tail`` of the
            samples and the force axes, N (None without force axes).
        rms_pos_error: RMS of x_d − x over the samples and the impedance-
            controlled translational axes, m (None without such axes).
        rms_torque: RMS of the applied joint torque over samples and joints, N·m.
        contact_losses: how many times contact was lost (``contact_lost`` events).
        first_settling_time: the first time t_s after first contact from which, for
            ``dwell`` s, the tool stays in contact (``f_contact > 0``) and |f_e − f_d| ≤
            ``band`` · max |f_d| on every force axis, s (None when that never happens).
            Unlike ``force_settling_time`` the force may leave the band later: this is
            the *first* settling, after the impact's transient.
        contact_losses_after_settling: ``contact_lost`` events at or after t_s (None when
            the force never settles): the bounces of a settled contact, not those of
            the first impact.

    ``dwell``: why 0.1 s, in :func:`_first_settling`.
    """
    force = r.force_mask
    linear = np.array([not a.startswith("r") for a in r.axes], dtype=bool)
    n = len(r)
    err = r.f_e[:, force] - r.f_d[:, force]
    touching = np.flatnonzero(r.f_contact > 0) if n else np.zeros(0, int)
    out: dict = {"impact_overshoot": None, "force_settling_time": None}
    if err.size and touching.size:
        first = int(touching[0])
        out["impact_overshoot"] = float(np.max(err[first:]))
        level = band * float(np.max(np.abs(r.f_d[:, force])))
        outside = np.flatnonzero(np.any(~(np.abs(err) <= level), axis=1))
        outside = outside[outside >= first]
        last_out = int(outside[-1]) if outside.size else first - 1
        if last_out < n - 1:
            out["force_settling_time"] = float(r.t[max(last_out + 1, first)])
    steady = err[int((1.0 - tail) * n):]
    out["fe_steady_error"] = float(np.mean(np.abs(steady))) if steady.size else None
    imp = ~force & linear
    out["rms_pos_error"] = float(np.sqrt(np.mean(r.e[:, imp] ** 2))) \
        if imp.any() and n else None
    with np.errstate(over="ignore"):  # a run that blew up has an infinite RMS torque
        out["rms_torque"] = float(np.sqrt(np.mean(r.tau ** 2))) if n else None
    out["contact_losses"] = sum(e.kind == "contact_lost" for e in r.events)
    out["first_settling_time"] = t_s = _first_settling(r, err, touching, band, dwell)
    out["contact_losses_after_settling"] = None if t_s is None else sum(
        e.kind == "contact_lost" and e.t >= t_s for e in r.events)
    return out


def _first_settling(r: SimulationResult, err: np.ndarray, touching: np.ndarray,
                    band: float, dwell: float) -> float | None:
    """The start of the first ``dwell``-long run of samples in contact and within the band, s.

    Args:
        err: (N, f) f_e − f_d on the force axes, N; touching: samples with contact.
        band: the fraction of max |f_d| allowed; dwell: s.

    ``dwell`` (0.1 s) is longer than a period of the bounces seen on the stiff walls
    (47–125 Hz, 8–21 ms) and than the oscillation guard's 64 ms window, so a bounce's
    brief crossing of the band is not a settling; contact is required too, because
    during a force ramp's first samples |f_d| is inside the band with the tool in the air.
    """
    n = len(r)
    if not err.size or not touching.size or n < 2:
        return None
    w = max(1, round(dwell / float(r.t[1] - r.t[0])))
    level = band * float(np.max(np.abs(r.f_d[:, r.force_mask])))
    ok = np.all(np.abs(err) <= level, axis=1) & (r.f_contact > 0)
    ok[:int(touching[0])] = False
    # runs of w consecutive ok samples: a window sum of w
    run = np.convolve(ok.astype(np.int64), np.ones(w, dtype=np.int64), mode="valid")
    starts = np.flatnonzero(run == w)
    return float(r.t[starts[0]]) if starts.size else None


def _growth(f: np.ndarray, floor: float = 1e-3) -> float | None:
    """(RMS of Δ²f over the last quarter + floor) / (the same over the quarter before).

    f: (N, k) force samples, N; floor: N.
    """
    d2 = np.diff(f, 2, axis=0)
    n = len(f)
    a, b = d2[int(0.5 * n):int(0.75 * n)], d2[int(0.75 * n):]
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if not a.size or not b.size:
        return None
    return (float(np.sqrt(np.mean(b**2))) + floor) / (float(np.sqrt(np.mean(a**2))) + floor)


def posture_metrics(r: SimulationResult, robot: RobotModel, task: TaskSpace,
                    q_posture: np.ndarray) -> dict:
    """How far a redundant arm drifts from a posture in its task's null space.

    The task fixes m of the n joint-space directions; the other n − m (the
    self-motion, e.g. a 7-DOF arm's elbow swivel) are free. This measures the
    posture error in them: e_null = (I − J_t⁺ J_t)(q − q_posture), with J_t
    the task Jacobian at q and J_t⁺ its Moore–Penrose inverse. A joint-space
    posture impedance with uniform stiffness is at rest exactly when
    e_null = 0 (its torque, projected by N̂ᵀ, vanishes when K e ⊥ null(J_t)).

    Keys (rad):
        max_posture_error: max over samples of ‖q − q_posture‖∞ (plain; it
            includes what the task itself requires).
        max_nullspace_posture_error: max over samples of ‖e_null‖₂.
        final_nullspace_posture_error: ‖e_null‖₂ at the last sample.
    """
    q_posture = np.asarray(q_posture, dtype=float)
    n = len(r)
    if n == 0:
        return {}
    # logs are joint angles; the posture may be a configuration (continuous joints)
    err = r.q - robot.angles(robot.configuration(q_posture))
    for i in robot.continuous_dofs:  # the shorter way round
        err[:, i] = np.angle(np.exp(1j * err[:, i]))
    J_t = np.array([task.project(robot.tool_jacobian(robot.configuration(r.q[k])))
                    for k in range(n)])  # (N, m, n)
    # One stacked pseudo-inverse (numpy's SVD gufunc: per matrix the same LAPACK call, so
    # bit for bit the per-sample pinv; a third of the time on a 7-DOF run's 3000 samples).
    J_pinv = np.linalg.pinv(J_t)  # (N, n, m)
    e_null = np.empty(n)
    for k in range(n):
        e_null[k] = np.linalg.norm(err[k] - J_pinv[k] @ (J_t[k] @ err[k]))
    return {
        "max_posture_error": float(np.max(np.abs(err))),
        "max_nullspace_posture_error": float(np.max(e_null)),
        "final_nullspace_posture_error": float(e_null[-1]),
    }
