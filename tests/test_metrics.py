"""The force-tracking metrics against closed forms on made-up runs."""

import numpy as np
import pytest

from hybrid_impedance.simulation.events import Event
from hybrid_impedance.simulation.loop import SimulationResult
from hybrid_impedance.simulation.metrics import compute_metrics, force_tracking_metrics


def _run(f_e, f_d, e_x, tau, dt=1e-3, events=()) -> SimulationResult:
    """A two-axis run (force on z, impedance on x) with the given signals."""
    N = len(f_e)
    z = np.zeros((N, 2))
    zn = np.zeros((N, 2))

    def pair(a, b):
        return np.column_stack([a, b])
    return SimulationResult(
        axes=("z", "x"), force_mask=np.array([True, False]), t=np.arange(N) * dt, q=zn, dq=zn,
        ddq=zn, tau=tau, tau_friction=zn, tau_contact=zn, p_world=np.zeros((N, 3)),
        p_ref=np.zeros((N, 3)), x=z, x_ref=z, dx=z, dx_ref=z, e=pair(np.zeros(N), e_x), de=z,
        xdd_t=z, phi=z, eps=z, x_t=z, f_e=pair(f_e, np.zeros(N)), f_d=pair(f_d, np.zeros(N)),
        f_contact=np.abs(f_e), penetration=np.zeros(N), env_state=np.zeros((N, 1)),
        sigma_min=np.ones(N), damping=np.zeros(N), events=list(events))


def test_an_exponential_impact_transient_gives_its_closed_forms():
    dt, N, t_c, A, T = 1e-3, 1000, 0.1, 3.0, 0.05
    t = np.arange(N) * dt
    f_d = np.full(N, 10.0)
    f_e = np.where(t >= t_c, f_d + A * np.exp(-(t - t_c) / T), 0.0)
    m = force_tracking_metrics(_run(f_e, f_d, np.zeros(N), np.ones((N, 2))))
    assert m["impact_overshoot"] == pytest.approx(A)
    # |A e^{-τ/T}| ≤ 5 % of 10 N from τ = T ln(A / 0.5) on
    assert m["force_settling_time"] == pytest.approx(t_c + T * np.log(A / 0.5), abs=dt)
    tail = t >= 0.9
    assert m["fe_steady_error"] == pytest.approx(np.mean(A * np.exp(-(t[tail] - t_c) / T)))


def test_rms_figures_and_contact_losses():
    N = 400
    t = np.arange(N) * 1e-3
    e_x = 0.002 * np.sin(2 * np.pi * 5 * t)  # 5 Hz over 0.4 s: whole periods
    tau = np.column_stack([np.full(N, 3.0), np.full(N, -4.0)])
    events = [Event(0.1, "contact_lost", {}), Event(0.2, "contact_made", {}),
              Event(0.3, "contact_lost", {})]
    m = force_tracking_metrics(_run(np.ones(N), np.ones(N), e_x, tau, events=events))
    assert m["rms_pos_error"] == pytest.approx(0.002 / np.sqrt(2), rel=1e-9)
    assert m["rms_torque"] == pytest.approx(np.sqrt((9 + 16) / 2))
    assert m["contact_losses"] == 2
    assert m["fe_steady_error"] == 0.0 and m["impact_overshoot"] == 0.0


def test_a_force_that_never_settles_and_a_run_without_contact():
    N = 300
    t = np.arange(N) * 1e-3
    f_d = np.full(N, 10.0)
    wobble = f_d + 2.0 * np.sign(np.sin(2 * np.pi * 20 * t) + 1e-12)
    assert force_tracking_metrics(_run(wobble, f_d, np.zeros(N), np.ones((N, 2))))[
        "force_settling_time"] is None
    free = force_tracking_metrics(_run(np.zeros(N), f_d, np.zeros(N), np.ones((N, 2))))
    assert free["impact_overshoot"] is None and free["force_settling_time"] is None
    assert free["fe_steady_error"] == pytest.approx(10.0)


def test_compute_metrics_includes_them():
    N = 200
    r = _run(np.full(N, 5.0), np.full(N, 5.0), np.zeros(N), np.ones((N, 2)))
    m = compute_metrics(r)
    for key in ("impact_overshoot", "force_settling_time", "fe_steady_error", "rms_pos_error",
                "rms_torque", "contact_losses"):
        assert key in m
    assert m["force_settling_time"] == 0.0


def test_contact_losses_after_the_first_settling():
    """Bounces of the first impact (0.1–0.2 s) are before the first settling; the force is
    then in the band and in contact from 0.25 s, so two later losses (0.6, 0.8 s) count."""
    dt, N = 1e-3, 1000
    t = np.arange(N) * dt
    f_d = np.full(N, 10.0)
    f_e = np.where(t >= 0.25, 10.0, np.where(np.sin(2 * np.pi * 50 * t) > 0, 15.0, 0.0))
    f_e[(t >= 0.6) & (t < 0.61)] = 0.0  # two short losses after settling, 10 ms each
    f_e[(t >= 0.8) & (t < 0.81)] = 0.0
    f_e[t < 0.1] = 0.0
    edges = np.flatnonzero(np.diff((f_e > 0).astype(int)) == -1) + 1
    events = [Event(float(t[k]), "contact_lost", {}) for k in edges]
    assert len(events) == 7 + 2  # 7 bounces in 0.1–0.25 s at 50 Hz (0.11, 0.13, … 0.23 s)
    m = force_tracking_metrics(_run(f_e, f_d, np.zeros(N), np.ones((N, 2)), events=events))
    assert m["first_settling_time"] == pytest.approx(0.25, abs=dt)
    assert m["contact_losses"] == 9 and m["contact_losses_after_settling"] == 2
    # a dwell longer than the longest settled stretch (0.61–0.8 s is 0.19 s, 0.81–1 s
    # is 0.19 s, 0.25–0.6 s is 0.35 s): no settling, no count
    m = force_tracking_metrics(_run(f_e, f_d, np.zeros(N), np.ones((N, 2)), events=events),
                               dwell=0.36)
    assert m["first_settling_time"] is None and m["contact_losses_after_settling"] is None


def test_a_small_force_reference_in_the_air_is_not_settled():
    """During a ramp's first samples |f_d| is inside the band; off the wall that is no
    settling (contact is required): the settling starts when contact does."""
    dt, N = 1e-3, 600
    t = np.arange(N) * dt
    f_d = 10.0 * t / t[-1]
    f_e = np.where(t >= 0.3, f_d, 0.0)
    m = force_tracking_metrics(_run(f_e, f_d, np.zeros(N), np.ones((N, 2))))
    assert m["first_settling_time"] == pytest.approx(0.3, abs=dt)
