"""The integrators: closed forms, orders of accuracy, stiff stability, the step check,
and continuous joints integrated on their manifold."""

import re

import numpy as np
import pinocchio as pin
import pytest

from hybrid_impedance.errors import ParameterError
from hybrid_impedance.plants import PinocchioPlant as Plant
from hybrid_impedance.plants import integrate_stacked, step_check
from hybrid_impedance.plants.environments import FreeSpace
from hybrid_impedance.plants.integrators import (
    flat_retract,
    friction_substep,
    implicit_friction_velocity,
    rk4_step,
    split_step,
)
from hybrid_impedance.plants.step_check import check_integration_step, friction_terms, step_limit
from hybrid_impedance.robot import Friction, example_robot_data_path, load_urdf

from .conftest import PUMA

KINOVA = "kinova_description/robots/kinova.urdf"


def test_rk4_on_a_linear_system_is_the_fourth_order_taylor_polynomial(rng):
    A = rng.standard_normal((4, 4))
    y0, h = rng.standard_normal(4), 0.1
    hA = h * A
    P = np.eye(4) + hA + hA @ hA / 2 + hA @ hA @ hA / 6 + hA @ hA @ hA @ hA / 24
    assert np.allclose(rk4_step(lambda y: A @ y, y0, h), P @ y0, rtol=0, atol=1e-14)


def _law(b, fc, vs):
    f = Friction(np.asarray(b, float), np.asarray(fc, float), vs)
    return f.torque_and_slope


def test_friction_slope_matches_finite_differences(rng):
    f = Friction(np.array([2.0, 1.0, 0.5]), np.array([2.0, 1.0, 3.0]), 0.01)
    for _ in range(20):
        v = 0.03 * rng.standard_normal(3)
        d, s = f.torque_and_slope(v)
        e = 1e-7
        fd = (f.torque(v + e) - f.torque(v - e)) / (2 * e)
        assert np.allclose(d, f.torque(v)) and np.allclose(s, fd, rtol=1e-6)


def test_backward_euler_solves_its_equation_from_any_start(rng):
    M = np.array([[0.3, 0.05], [0.05, 0.02]])
    law = _law([2.0, 1.0], [2.0, 1.0], 0.01)
    for _ in range(20):
        v0, c = rng.standard_normal(2), 10 ** rng.uniform(-5, -1)
        v = implicit_friction_velocity(M, v0, c, law)
        assert np.linalg.norm(M @ (v - v0) + c * law(v)[0]) < 1e-10 * (1 + np.linalg.norm(M @ v0))
        # the solution is unique (a strictly convex minimum): another start finds it
        v2 = implicit_friction_velocity(M, v0, c, law, v_guess=v0 + rng.standard_normal(2))
        assert np.allclose(v, v2, atol=1e-10)


def test_friction_substep_is_second_order_and_l_stable():
    # M v' = -b v: v(h) = exp(-b h / M) v0
    M, b, v0 = np.array([[2.0]]), 3.0, np.array([1.0])
    law = _law([b], [0.0], 0.01)
    errs = []
    for N in (10, 20, 40):
        v, h = v0.copy(), 1.0 / N
        for _ in range(N):
            v = friction_substep(M, v, h, law)
        errs.append(abs(v[0] - np.exp(-b / 2.0)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.1), orders
    # very stiff (h b / M = 10⁴): the velocity is damped out, not flipped (no chatter)
    v = friction_substep(M, v0, 1.0, _law([2e4], [0.0], 0.01))
    assert abs(v[0]) < 1e-3         # R(z) → 0 as z → −∞ (explicit RK4: R ≈ z⁴/24 ≈ 4 × 10¹⁴)


def test_split_step_without_friction_is_rk4_bit_for_bit(rng):
    A = rng.standard_normal((6, 6))

    def f(y):
        return A @ y

    y0 = rng.standard_normal(6)
    y1 = split_step(f, y0, 0.01, 3, 3, lambda q: np.eye(3), _law(np.zeros(3), np.zeros(3), 0.01))
    assert np.array_equal(y1, rk4_step(f, y0, 0.01, flat_retract))


def _plant(fc, vs=0.01):
    robot = load_urdf(PUMA, "tool")
    return robot, Plant(robot, Friction(np.array([2.0, 1.0]), np.array(fc, float), vs),
                        FreeSpace())


def test_implicit_friction_at_1_ms_matches_a_fine_rk4_reference():
    """A light PUMA link with stiff Coulomb friction (1 ms RK4 is unstable) under gravity
    and a torque: the IMEX scheme at 1 ms and 0.5 ms against explicit RK4 at 10 µs."""
    robot, plant = _plant([2.0, 20.0], vs=0.01)
    q0 = np.array([-1.0, 2.0])
    tau = pin.computeGeneralizedGravity(robot.model, robot.data, q0) + np.array([3.0, 10.0])
    lim = step_limit(robot.mass_matrix(q0), friction_terms(
        ["joint1", "joint2"], plant.friction.viscous, plant.friction.coulomb, 0.01), "rk4")
    assert lim.h_max < 1e-3 and lim.term.joint == "joint2"
    y0 = np.concatenate([q0, [0.0, 0.0]])
    errs = []
    for h in (1e-3, 5e-4):
        y_ref, y = y0.copy(), y0.copy()
        for _ in range(int(round(0.2 / h))):  # 0.2 s
            y_ref = integrate_stacked(plant, y_ref, tau, h, int(round(h / 1e-5)), "rk4")
            y = integrate_stacked(plant, y, tau, h, 1, "imex")
        errs.append(np.max(np.abs(y - y_ref)))
    # joint 2 sticks (1.1 mrad of creep in 0.2 s), joint 1 slides (7.3 mrad): at 1 ms the
    # error is 1.0e-7 (rad, rad/s; docs/arms.md), and it falls with the step
    assert errs[0] < 3e-7 and errs[0] / errs[1] > 3.0, errs
    # the operator split (kept for comparison) creeps: 5.5e-4 at 1 ms
    y_split = y0.copy()
    free = Plant(robot, Friction.none(2), FreeSpace())
    for _ in range(200):
        y_split = split_step(lambda x: free.derivative(x, tau), y_split, 1e-3, 2, 2,
                             robot.mass_matrix, plant.friction.torque_and_slope)
    assert np.max(np.abs(y_split - y_ref)) > 1000 * errs[0]


@pytest.mark.parametrize("method,limit", [("rk4", 2.785), ("euler", 2.0)])
def test_step_limit_of_a_damper_and_a_spring_is_the_closed_form(method, limit):
    M = np.array([[0.5]])
    lim = step_limit(M, friction_terms(["j"], np.array([4.0]), np.array([0.0]), 0.01), method)
    assert lim.h_max == pytest.approx(limit * 0.5 / 4.0, rel=2e-3)
    spring = step_check.LinearTerm("spring", None, stiffness=np.array([[200.0]]))
    lim = step_limit(M, [spring], "rk4")
    assert lim.h_max == pytest.approx(2.828 / 20.0, rel=2e-3)        # ω = 20 rad/s
    # friction integrated implicitly is not checked; the spring still is
    both = friction_terms(["j"], np.array([400.0]), np.array([0.0]), 0.01) + [spring]
    lim = step_limit(M, both, "imex")
    assert lim.term is spring


def test_step_check_names_the_joint_and_the_term():
    robot, plant = _plant([0.0, 20.0])
    # a domain error on the step h (the builder adds the key simulation.integration_step)
    with pytest.raises(ParameterError, match=re.escape(
            "h: 0.001 s is too long for explicit rk4 (rk4): "
            "the Coulomb friction f_c/v_s on joint 'joint2' (20 N·m / 0.01 rad/s")) as info:
        check_integration_step(robot, plant.friction, np.array([-1.0, 2.0]), 1e-3, "rk4")
    assert "imex" in str(info.value)
    check_integration_step(robot, plant.friction, np.array([-1.0, 2.0]), 1e-3,
                           "imex")


def test_continuous_joints_integrate_like_the_same_arm_with_revolute_joints(tmp_path):
    """The stock Kinova (3 continuous joints, nq = 9) against the same URDF with those
    joints revolute (nq = 6): the same motion in joint angles, RK4 and the split scheme."""
    path = example_robot_data_path(KINOVA)
    text = path.read_text()
    flat = tmp_path / "kinova_revolute.urdf"
    flat.write_text(text.replace('type="continuous"', 'type="revolute"'))  # limits ±2π
    cont = load_urdf(path, "j2s6s200_end_effector")
    rev = load_urdf(flat, "j2s6s200_end_effector")
    assert (cont.nq, rev.nq) == (9, 6)
    fr = Friction(np.full(6, 1.0), np.full(6, 1.0), 0.01)
    a0 = np.array([2.9, 2.5, 2.0, -3.1, 2.0, 3.1])   # near ±π on the continuous joints
    dq0 = np.array([2.0, 0.1, -0.1, -4.0, 0.2, 1.5])
    for method in ("rk4", "imex"):
        ys = []
        for robot in (cont, rev):
            plant = Plant(robot, fr, FreeSpace())
            y = np.concatenate([robot.configuration(a0), dq0])
            for _ in range(100):
                y = integrate_stacked(plant, y, np.zeros(6), 1e-3, 1, method)
            ys.append((robot.angles(y[:robot.nq]), y[robot.nq:]))
        (a_c, v_c), (a_r, v_r) = ys
        assert np.allclose(np.angle(np.exp(1j * (a_c - a_r))), 0, atol=1e-9)
        assert np.allclose(v_c, v_r, atol=1e-8)
        assert np.any(np.abs(a_r[[0, 3, 5]]) > np.pi), a_r  # a continuous joint crossed ±π


def test_ars343_tableau_satisfies_the_third_order_conditions():
    from hybrid_impedance.plants import integrators as ig

    def full(rows, diag=None):
        A = np.zeros((4, 4))
        for i, r in enumerate(rows):
            A[i, :len(r)] = r
        if diag is not None:
            A[1:, 1:] += np.diag([diag] * 3)
        return A

    AE, AI, b = full(ig._ARS_E), full(ig._ARS_I, ig._G3), np.array(ig._ARS_B)
    c = AE.sum(axis=1)
    assert np.allclose(AI.sum(axis=1), c, atol=1e-9)        # the same stage times
    for A in (AE, AI):
        assert np.isclose(b.sum(), 1) and np.isclose(b @ c, 0.5, atol=1e-9)
        assert np.isclose(b @ c ** 2, 1 / 3, atol=1e-9) and np.isclose(b @ A @ c, 1 / 6,
                                                                        atol=1e-9)
    # the coupling conditions of a third-order IMEX pair
    assert np.isclose(b @ AE @ c, 1 / 6, atol=1e-9) and np.isclose(b @ AI @ c, 1 / 6,
                                                                   atol=1e-9)
    # the implicit part is L-stable: R(z) = 1 + z bᵀ(I − z A)⁻¹ 1 → 0 as z → −∞
    z = -1e8
    R = 1 + z * b @ np.linalg.solve(np.eye(4) - z * AI, np.ones(4))
    assert abs(R) < 1e-6
