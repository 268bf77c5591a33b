"""Plant integration and the environment: conservation laws and closed forms."""

import numpy as np
import pinocchio as pin
import pytest

from hybrid_impedance.plants import PinocchioPlant, integrate_stacked
from hybrid_impedance.plants.environments import FreeSpace, MillsLockhorstWall
from hybrid_impedance.robot.model import Friction


def integrate(plant, q, dq, s, tau, dt, method="rk4"):
    """One step of the plant's integrator on (q, dq, s)."""
    n = plant.n
    y = integrate_stacked(plant, np.concatenate([q, dq, s]), tau, dt, 1, method)
    return y[:n], y[n:2 * n], y[2 * n:]


def _energy(robot, q, dq):
    return robot.kinetic_energy(q, dq) + robot.potential_energy(q)


def test_passive_frictionless_arm_conserves_energy(puma):
    plant = PinocchioPlant(puma, Friction.none(2), FreeSpace())
    q, dq, s = np.array([0.3, 0.8]), np.array([1.0, -2.0]), np.zeros(0)
    E0 = _energy(puma, q, dq)
    drift = 0.0
    for _ in range(2000):  # 2 s of free swinging at 1 ms RK4
        q, dq, s = integrate(plant, q, dq, s, np.zeros(2), 1e-3)
        drift = max(drift, abs(_energy(puma, q, dq) - E0))
    assert np.linalg.norm(dq) > 0.5  # it really moved
    assert drift / abs(E0) < 1e-6


def test_euler_is_worse_than_rk4(puma):
    """Explicit Euler gains energy; a check that the test above can fail."""
    plant = PinocchioPlant(puma, Friction.none(2), FreeSpace())
    q, dq, s = np.array([0.3, 0.8]), np.array([1.0, -2.0]), np.zeros(0)
    E0 = _energy(puma, q, dq)
    for _ in range(2000):
        q, dq, s = integrate(plant, q, dq, s, np.zeros(2), 1e-3, method="euler")
    assert abs(_energy(puma, q, dq) - E0) / abs(E0) > 1e-4


def test_friction_dissipates_power(puma):
    fr = Friction(np.array([2.0, 1.0]), np.array([2.0, 1.0]), 0.01)
    plant = PinocchioPlant(puma, fr, FreeSpace())
    q, dq, s = np.array([0.3, 0.8]), np.array([1.0, -2.0]), np.zeros(0)
    E = _energy(puma, q, dq)
    for _ in range(500):
        q, dq, s = integrate(plant, q, dq, s, np.zeros(2), 1e-3)
        E_new = _energy(puma, q, dq)
        assert E_new <= E + 1e-9
        E = E_new


def test_wall_static_force_is_ke1_delta():
    wall = MillsLockhorstWall([0.4, 0, 0], [-1, 0, 0], Ke1=1e4, Ke2=3e4, Be=100)
    delta = 2e-3
    p = np.array([0.4 + delta, 0, 0.1])
    s = wall.initial_state()
    dt = 1e-4
    for _ in range(20000):  # 2 s: 600 time constants of Be/Ke2
        F, ds = wall.force_and_rate(p, np.zeros(3), s)
        s = s + dt * ds
    assert F == pytest.approx([-1e4 * delta, 0, 0], rel=1e-9)


def test_wall_relaxation_closed_form():
    """A penetration held at δ: x_i = δ (1 − e^{−t Ke2/Be}), f = Ke1 δ + Ke2 δ e^{−t Ke2/Be}."""
    Ke1, Ke2, Be, delta = 1e4, 1e4, 100.0, 1e-3
    wall = MillsLockhorstWall([0, 0, 0], [0, 0, 1], Ke1, Ke2, Be)
    p = np.array([0.0, 0.0, -delta])
    s, t, dt = wall.initial_state(), 0.0, 1e-4
    for _ in range(300):
        k1 = wall.force_and_rate(p, np.zeros(3), s)[1]
        k2 = wall.force_and_rate(p, np.zeros(3), s + dt / 2 * k1)[1]
        k3 = wall.force_and_rate(p, np.zeros(3), s + dt / 2 * k2)[1]
        k4 = wall.force_and_rate(p, np.zeros(3), s + dt * k3)[1]
        s, t = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + dt
    decay = np.exp(-t * Ke2 / Be)
    assert s[0] == pytest.approx(delta * (1 - decay), rel=1e-8)
    assert wall.normal_force(p, s) == pytest.approx(Ke1 * delta + Ke2 * delta * decay, rel=1e-8)


def test_wall_is_unilateral():
    wall = MillsLockhorstWall([0, 0, 0], [0, 0, 1], 1e4, 1e4, 100.0)
    # In free space: no force, internal state relaxes towards zero.
    F, ds = wall.force_and_rate(np.array([0, 0, 0.01]), np.zeros(3), np.array([1e-3]))
    assert np.all(F == 0) and ds[0] < 0
    # Touching with the internal state ahead of the surface: it never pulls.
    F, _ = wall.force_and_rate(np.array([0, 0, -1e-4]), np.zeros(3), np.array([1e-2]))
    assert np.all(F == 0)
    # Behind the surface: pushes outward along the normal only (frictionless).
    F, _ = wall.force_and_rate(np.array([0.3, -0.2, -1e-3]), np.array([1.0, 2, 0]), np.zeros(1))
    assert F[2] > 0 and F[0] == 0 and F[1] == 0


def test_log_satisfies_equation_of_motion(paper_cfg):
    """On every row: M q̈ + C q̇ + g + d(q̇) = τ − Jᵀ f_e (eq 1) with the true model."""
    from hybrid_impedance.experiment.run import run_case

    run = run_case(paper_cfg.cases["without_nn"])
    r, robot = run.result, run.built.robot
    data = robot.model.createData()
    worst = 0.0
    for k in range(0, len(r), 97):
        lhs = pin.rnea(robot.model, data, r.q[k], r.dq[k], r.ddq[k]) + r.tau_friction[k]
        worst = max(worst, np.abs(lhs - (r.tau[k] + r.tau_contact[k])).max())
    assert worst < 1e-9
    assert np.abs(r.tau_contact).max() > 1.0  # the wall pushed back
