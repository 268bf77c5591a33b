"""6-DOF (UR5) and 7-DOF (Panda) arms: task-space terms, the generalized inverse, IK.

Every check runs on the code path the controller uses (``RobotModel.state``,
``TaskSpace.project/error``, ``controller.task_inverse``).
"""

import numpy as np
import pinocchio as pin
import pytest

from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.control.controller import (
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
    SingularityDamping,
    task_inverse,
)
from hybrid_impedance.control.ik import solve_ik
from hybrid_impedance.control.task import TaskSpace, frame_from_normal
from hybrid_impedance.errors import FrameNotFoundError, ReachabilityError, URDFError
from hybrid_impedance.robot import example_robot_data_path, load_urdf

ALL6 = ("x", "y", "z", "rx", "ry", "rz")


def _task(axes_force=("z",), axes_imp=("x", "y", "rx", "ry", "rz")):
    R = frame_from_normal([-0.3, 0.2, 0.9], [0, 1, 0])  # a tilted surface: nothing aligned
    return TaskSpace(R, [0.4, 0.0, 0.2], axes_force, axes_imp)


def _states(robot, rng, k=4, task=None):
    """k random states within the joint limits; with a task, only where its Jacobian is
    well away from singular (σ_min > 0.05)."""
    lo, hi = robot.position_limits
    lo, hi = np.maximum(lo, -2.5), np.minimum(hi, 2.5)
    found = 0
    while found < k:
        q = lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.n)
        if task is not None and np.linalg.svd(task.project(robot.tool_jacobian(q)),
                                              compute_uv=False)[-1] < 0.05:
            continue
        found += 1
        yield q, rng.normal(0, 1.0, robot.n)


def test_arms_load_with_their_dimensions(ur5, panda):
    assert ur5.n == 6 and panda.n == 7
    assert "panda_finger_joint1" not in panda.joint_names
    # z1: its gripper joint shares a name with a link frame; the link's frame is taken
    z1 = load_urdf(example_robot_data_path("z1_description/urdf/z1.urdf"), "gripperStator",
                   locked_joints=["jointGripper"])
    assert z1.n == 6 and z1.model.frames[z1.tool_id].type == pin.FrameType.BODY


def test_continuous_joints_load_and_bad_names_are_refused():
    # the stock Kinova URDF: three continuous joints, q = (cos θ, sin θ) on each
    kin = load_urdf(example_robot_data_path("kinova_description/robots/kinova.urdf"),
                    "j2s6s200_end_effector")
    assert (kin.n, kin.nq, kin.continuous_dofs) == (6, 9, (0, 3, 5))
    lo, hi = kin.position_limits
    assert np.all(np.isinf(lo[[0, 3, 5]])) and np.all(np.isfinite(lo[[1, 2, 4]]))
    a = np.array([3.0, 2.0, 2.5, -3.1, 2.0, 1.0])
    q = kin.configuration(a)
    assert np.allclose(kin.angles(q), a, atol=1e-12)
    # the difference of a continuous joint goes the shorter way round ±π
    assert np.isclose(kin.difference(kin.configuration(a), kin.configuration(
        a + [0.4, 0, 0, 0, 0, 0]))[0], 0.4)
    with pytest.raises(FrameNotFoundError, match="did you mean 'tool0'"):
        load_urdf(example_robot_data_path("ur_description/urdf/ur5_robot.urdf"), "tool_0")
    with pytest.raises(URDFError, match="has no file"):
        example_robot_data_path("ur_description/urdf/ur6.urdf")


def test_jacobian_matches_finite_differences(arm, rng):
    h = 1e-7
    for q, _ in _states(arm, rng):
        J = arm.state(q, np.zeros(arm.n)).J
        T = arm.tool_pose(q)
        J_fd = np.zeros_like(J)
        for i in range(arm.n):
            Tp = arm.tool_pose(q + h * np.eye(arm.n)[i])
            J_fd[:3, i] = (Tp.translation - T.translation) / h
            J_fd[3:, i] = pin.log3(Tp.rotation @ T.rotation.T) / h  # world-axes ω
        assert np.allclose(J, J_fd, atol=2e-6)


def test_jdot_qdot_matches_finite_differences(arm, rng):
    """J̇q̇ (linear and angular rows) = d/dt (J q̇) along q(t) = q + t q̇."""
    h = 1e-6
    for q, dq in _states(arm, rng):
        st = arm.state(q, dq)
        fd = (arm.tool_jacobian(q + h * dq) - arm.tool_jacobian(q - h * dq)) @ dq / (2 * h)
        assert np.allclose(st.Jdot_dq, fd, atol=1e-6)
        task = _task()
        assert np.allclose(task.project(st.Jdot_dq), task.project(fd), atol=1e-6)


def test_orientation_error_derivative(arm, rng):
    """d/dt log(R_d Rᵀ) = Jlog3(E)(Eᵀ ω_d − ω) exactly, and ω_d − ω to first order in e.

    R moves with the arm along q(t) = q + t q̇, R_d rotates at ω_d (world axes);
    the controller's ė on rotational rows is ω_d − ω (task axes).
    """
    task = _task((), ALL6)
    h = 1e-6
    for q, dq in _states(arm, rng):
        w_d = rng.normal(0, 1.0, 3)
        for size in (0.3, 1e-3):
            R_d0 = pin.exp3(rng.normal(0, 1, 3) * size / np.sqrt(3)) @ arm.tool_pose(q).rotation

            def e_rot(t, R_d0=R_d0, q=q, dq=dq, w_d=w_d):
                T = arm.tool_pose(q + t * dq)
                return task.error(T.translation, T.rotation, T.translation,
                                  pin.exp3(t * w_d) @ R_d0)[3:]

            de_fd = (e_rot(h) - e_rot(-h)) / (2 * h)
            st = arm.state(q, dq)
            w = st.J[3:] @ dq
            E = R_d0 @ arm.tool_pose(q).rotation.T
            exact = task.R_world_task.T @ (pin.Jlog3(E) @ (E.T @ w_d - w))
            assert np.allclose(de_fd, exact, atol=1e-6)
            # the controller's ė: ω_d − ω in task axes, exact at e = 0, O(|e|) away
            de_ctrl = task.project(np.r_[np.zeros(3), w_d] - st.J @ dq)[3:]
            e = np.linalg.norm(pin.log3(E))
            assert np.linalg.norm(de_fd - de_ctrl) <= 2 * e * (np.linalg.norm(w_d)
                                                              + np.linalg.norm(w)) + 1e-6


def test_generalized_inverse_identities(arm, rng):
    """J_t J̄ = I, N̂² = N̂, J_t N̂ = 0, J_t M̂⁻¹ N̂ᵀ = 0, N̂ M̂⁻¹ = M̂⁻¹ N̂ᵀ (the controller's inverse)."""
    task = _task()
    n = arm.n
    for q, dq in _states(arm, rng, task=task):
        st = arm.state(q, dq)
        J_t = task.project(st.J)
        inv = task_inverse(J_t, st.M, SingularityDamping())
        assert inv.damping == 0.0 and inv.sigma_min > 0.02
        N = inv.nullspace_projector(J_t)
        M_inv = np.linalg.inv(st.M)
        assert np.allclose(J_t @ inv.J_bar, np.eye(6), atol=1e-9)
        assert np.allclose(N @ N, N, atol=1e-9)
        assert np.allclose(J_t @ N, 0, atol=1e-9)
        assert np.allclose(J_t @ M_inv @ N.T, 0, atol=1e-9)          # dynamically consistent
        assert np.allclose(N @ M_inv, M_inv @ N.T, atol=1e-9)
        assert np.allclose(inv.Lambda, np.linalg.inv(J_t @ M_inv @ J_t.T), rtol=1e-9)
        assert np.linalg.matrix_rank(N, tol=1e-8) == n - 6
        tau0 = rng.normal(0, 5, n)
        assert np.allclose(inv.nullspace_torque(J_t, tau0), N.T @ tau0, atol=1e-9)
        if n == 6:  # square: J̄ is J_t⁻¹ and the null space is empty
            assert np.allclose(inv.J_bar, np.linalg.inv(J_t), atol=1e-8)


def test_controller_realises_target_acceleration_with_posture(panda, rng):
    """With its own model as the plant, τ gives J_t q̈ + J̇q̇ = ẍ_t + Φ on all six axes, and
    the posture term changes τ but not the task acceleration (7-DOF)."""
    task = _task()
    gains = ImpedanceGains.critically_damped([2.5] * 3 + [0.1] * 3, [250] * 3 + [10] * 3)
    ns = NullspaceGains(np.zeros(7), np.full(7, 50.0), np.full(7, 10.0))
    plain = HybridImpedanceController(panda, task, gains, NoCompensator(6), 1e-3)
    posture = HybridImpedanceController(panda, task, gains, NoCompensator(6), 1e-3, nullspace=ns)
    for q, dq in _states(panda, rng, task=task):
        st = panda.state(q, dq)
        w_e = np.r_[rng.normal(0, 5, 3), 0, 0, 0]
        R_ref = pin.exp3(rng.normal(0, 0.1, 3)) @ st.R_world_tool
        outs = []
        for ctrl in (plain, posture):
            ctrl.reset(st)
            outs.append(ctrl.step(st, st.p_world_tool + 0.01, R_ref, rng.normal(0, 0.1, 6),
                                  rng.normal(0, 0.5, 6), np.full(6, 5.0), w_e))
        J_t = task.project(st.J)
        for out in outs:
            ddq = np.linalg.solve(st.M, out.tau - st.h - st.J.T @ w_e)
            assert np.allclose(J_t @ ddq + task.project(st.Jdot_dq), out.xdd_t + out.phi,
                               atol=1e-8)
        assert np.linalg.norm(outs[1].tau - outs[0].tau) > 1e-2


def test_damped_inverse_near_the_wrist_singularity(ur5):
    """Approaching q5 = 0 (UR5 wrist: joints 4 and 6 aligned) for a fixed ẍ*: the undamped
    task torque grows like 1/σ; the damped one never exceeds what the undamped law reaches
    at the threshold, and at σ = 0 it is finite, with Λ̂ u = u / (λ² c) exactly. Nothing
    changes above the threshold."""
    task = TaskSpace(np.eye(3), np.zeros(3), (), ALL6)
    d = SingularityDamping()
    off = SingularityDamping(1e-12, 0.0)
    xdd = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    regular, damped, undamped_times_sigma = [], [], []
    for q5 in (0.3, 0.1, 0.07, 0.05, 0.03, 1e-2, 1e-3, 1e-4, 0.0):
        q = np.array([0.0, -1.2, 1.5, -0.3, q5, 0.0])
        st = ur5.state(q, np.zeros(6))
        J_t = task.project(st.J)
        inv = task_inverse(J_t, st.M, d)
        tau = np.linalg.norm(J_t.T @ inv.Lambda @ xdd)
        if inv.sigma_min >= d.sigma_threshold:
            assert inv.damping == 0
            assert np.allclose(inv.Lambda, task_inverse(J_t, st.M, off).Lambda)
            regular.append(tau)
            continue
        assert inv.damping == pytest.approx(d.lambda2(inv.sigma_min))
        damped.append(tau)
        if q5 > 0:
            raw = task_inverse(J_t, st.M, off)
            undamped_times_sigma.append(np.linalg.norm(J_t.T @ raw.Lambda @ xdd)
                                        * inv.sigma_min)
        else:  # exactly singular: A u = 0, so Λ̂ u = u / (λ_max² c)
            U, s, Vt = np.linalg.svd(J_t)
            u, v = U[:, -1], Vt[-1]
            c = v @ np.linalg.solve(st.M, v)
            assert np.allclose(inv.Lambda @ u, u / (d.max_damping**2 * c), rtol=1e-6)
    assert len(regular) >= 2 and len(damped) >= 4
    assert max(damped) <= regular[-1]
    assert damped[-1] < regular[0]   # at σ = 0, less than far from the singularity
    # undamped: τ·σ tends to a constant, i.e. τ ∝ 1/σ (6000× the damped torque at q5 = 1e-4)
    assert undamped_times_sigma[-1] == pytest.approx(undamped_times_sigma[-2], rel=0.05)
    assert d.lambda2(d.sigma_threshold) == 0.0                  # continuous at the threshold
    assert d.lambda2(0.0) == d.max_damping**2


def test_ik_reaches_a_six_d_pose_and_stays_near_the_seed(arm, rng):
    task = _task((), ALL6)
    lo, hi = arm.position_limits
    for _ in range(3):
        q_true = np.clip(rng.uniform(-1.5, 1.5, arm.n), lo + 0.3, hi - 0.3)
        T = arm.tool_pose(q_true)
        seed = q_true + rng.normal(0, 0.1, arm.n)
        q = solve_ik(arm, task, T.translation, T.rotation, seed)
        T_ik = arm.tool_pose(q)
        assert np.allclose(T_ik.translation, T.translation, atol=1e-8)
        assert np.linalg.norm(pin.log3(T_ik.rotation @ T.rotation.T)) < 1e-8
        assert np.all(q >= lo) and np.all(q <= hi)
        assert np.abs(q - seed).max() < 1.0   # the seed picks the branch


def test_unreachable_pose_is_a_clear_error(arm):
    task = _task((), ALL6)
    q = np.zeros(arm.n)
    R = arm.tool_pose(q).rotation
    with pytest.raises(ReachabilityError, match=r"cannot reach the pose p = \[2.0, 0.0, 0.5\] m "
                       r"on axes \['x', 'y', 'z', 'rx', 'ry', 'rz'\]"):
        solve_ik(arm, task, np.array([2.0, 0.0, 0.5]), R, q)
