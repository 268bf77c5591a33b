"""6-D control end to end: the orientation law, singularities, redundancy (UR5, Panda)."""

import numpy as np
import pinocchio as pin
import pytest

import hybrid_impedance as hi
from hybrid_impedance.experiment.run import run_case

from .conftest import PANDA_WALL, UR5_WALL, short_case

ALL6 = ["x", "y", "z", "rx", "ry", "rz"]
PERFECT = {"estimate": {"mass_scale": 1.0, "com_scale": 1.0, "inertia_scale": 1.0},
           "robot": {"friction": {"viscous": 0.0, "coulomb": 0.0}}}


def test_perfect_model_follows_target_dynamics_on_all_six_axes():
    """UR5 on the wall, no model error, no friction: eq 10 on the force axis and eq 12 on the
    five impedance axes, the three rotational ones included (e = log(R_d Rᵀ), ė = ω_d − ω,
    ë = α_d − ω̇), hold at every sample to rounding."""
    run = run_case(short_case(UR5_WALL, "without_nn", 1.0, **PERFECT))
    r, sc = run.result, run.built
    g, task = sc.gains, sc.task
    assert task.axes == ("z", "x", "y", "rx", "ry", "rz")
    worst = np.zeros(6)
    for k in range(0, len(r), 25):
        st = sc.robot.state(r.q[k], r.dq[k])
        xdd = task.project(st.J @ r.ddq[k] + st.Jdot_dq)   # exact task acceleration
        # eq 10, force axis: Md ẍ + Bd ẋ = f_d − f_e
        worst[0] = max(worst[0], abs(g.Md[0] * xdd[0] + g.Bd[0] * r.dx[k, 0]
                                     - (r.f_d[k, 0] - r.f_e[k, 0])))
        # eq 12, impedance axes (no tangential force, no moment at the tool point)
        edd = task.project(sc.reference.a[k])[1:] - xdd[1:]
        res = g.Md[1:] * edd + g.Bd[1:] * r.de[k, 1:] + g.Kd[1:] * r.e[k, 1:]
        worst[1:] = np.maximum(worst[1:], np.abs(res))
    assert worst.max() < 1e-8, worst
    # the reference does turn the tool: the rotational rows are exercised
    assert np.abs(r.x_ref[:, 5] - r.x_ref[0, 5]).max() > 0.05   # 0.3 rad over 3 s
    assert run.metrics["sse_rot"] < 1e-6 and run.metrics["sse_pos"] < 1e-6


class _Step:
    """Hold the start position; orientation reference rotated by w (world axes) from t = 0."""

    def __init__(self, w):
        self.w = np.asarray(w, float)

    def sample(self, t, p_start, R_start):
        N = len(t)
        return (np.tile(p_start, (N, 1)), np.tile(pin.exp3(self.w) @ R_start, (N, 1, 1)),
                np.zeros((N, 6)), np.zeros((N, 6)))


def test_orientation_step_response_has_the_right_sign_and_closed_form(ur5):
    """Perfect model in free space, critically damped impedance (ω_n = 10 rad/s) and a
    constant orientation reference exp(w) R_0: about a fixed axis the log-map law is exactly
    linear, so e(t) = w (1 + ω_n t) e^(−ω_n t) — a sign error anywhere (J's angular rows,
    log3's argument order, the task projection) makes it grow or settle elsewhere."""
    q0 = np.array([0.0, -1.2, 1.5, -0.3, 1.2, 0.3])
    T0 = ur5.tool_pose(q0)
    w = np.array([0.10, -0.15, 0.05])
    R_wt = pin.exp3(np.array([0.3, 0.2, -0.4]))  # a task frame not aligned with the world
    exp = hi.ContactExperiment(
        robot=ur5, wall=hi.FreeSpace(),
        task=hi.Task(force_axes=[], impedance_axes=ALL6, Md=[1.0] * 6, Kd=[100.0] * 6,
                     frame=(R_wt, np.zeros(3)), seed_posture=q0, motion=_Step(w),
                     start=hi.Start(T0.translation, rotation=T0.rotation, on_wall=False)),
        simulation=hi.Simulation(duration=1.0))
    r = exp.run().result
    e = r.e[:, 3:] @ R_wt.T          # back to world axes
    wn = 10.0
    closed = w * ((1 + wn * r.t) * np.exp(-wn * r.t))[:, None]
    assert np.abs(e - closed).max() < 0.01 * np.linalg.norm(w)
    big = np.linalg.norm(e, axis=1) > 1e-3 * np.linalg.norm(w)
    off_axis = np.linalg.norm(np.cross(e, w), axis=1)[big] / (
        np.linalg.norm(e, axis=1)[big] * np.linalg.norm(w))
    # what is left is the sampled-data residual (torque held 1 ms while q̈ varies)
    assert off_axis.max() < 2e-3                       # stays on the axis of w (rad)
    assert np.abs(r.e[:, :3]).max() < 1e-5            # the tool point does not move (m)
    assert np.linalg.norm(e[-1]) < 1e-3 * np.linalg.norm(w)


def _reach_beyond(ur5, damping, overshoot=0.02):
    """The UR5 stretches its elbow towards a point `overshoot` m beyond its reach, with the
    paper's model error and friction."""
    q_s = np.array([0.0, -0.6, 0.0, -1.0, -1.57, 0.0])      # elbow straight: singular
    q0 = np.array([0.0, -1.0, 0.8, -1.4, -1.57, 0.0])
    pin.forwardKinematics(ur5.model, ur5.data, q_s)
    shoulder, wrist = ur5.data.oMi[2].translation.copy(), ur5.data.oMi[4].translation.copy()
    radial = (wrist - shoulder) / np.linalg.norm(wrist - shoulder)
    T_s, T0 = ur5.tool_pose(q_s), ur5.tool_pose(q0)
    exp = hi.ContactExperiment(
        robot=hi.Robot.of(ur5, hi.Friction([2, 2, 2, 1, 1, 1.0], [2, 2, 2, 1, 1, 1.0], 0.1)),
        wall=hi.FreeSpace(),
        task=hi.Task(force_axes=[], impedance_axes=ALL6, Md=[2.5] * 3 + [0.1] * 3,
                     Kd=[250] * 3 + [10] * 3, frame=(np.eye(3), np.zeros(3)),
                     singularity=damping, seed_posture=q0,
                     start=hi.Start(T0.translation, rotation=T0.rotation, on_wall=False),
                     motion=hi.Line(hi.Pose(T_s.translation + overshoot * radial,
                                            rotation=T_s.rotation),
                                    duration=2.0, check_reachable=False)),  # beyond reach
        estimate=hi.Perturbation.uniform(1.2),
        simulation=hi.Simulation(duration=2.5))
    return exp.run()


def test_stretching_into_the_elbow_singularity_keeps_torques_bounded(ur5):
    run = _reach_beyond(ur5, hi.SingularityDamping())
    r = run.result
    assert r.completed
    assert np.all(np.abs(r.tau).max(axis=0) <= ur5.effort_limit)   # within the URDF's efforts
    assert r.sigma_min.min() < 0.05 and run.metrics["damped_samples"] > 0
    on = [e for e in r.events if e.kind == "singularity_damping_on"]
    assert on and on[0].values["sigma_min"] < 0.05
    ev = on[0].values
    assert set(ev) >= {"sigma_min", "q", "p_world", "direction"}
    assert abs(ev["q"][2]) < 0.5                        # it is the elbow that straightens
    d = np.array(list(ev["direction"].values()))
    assert np.linalg.norm(d[:3]) > 0.9                  # a translational direction is lost
    # without damping the same motion blows up
    raw = _reach_beyond(ur5, hi.SingularityDamping(1e-12, 0.0)).result
    assert not raw.completed or np.abs(raw.tau).max() > 10 * np.abs(r.tau).max()
    if not raw.completed:  # stopped by a per-cycle limit check, or at the first NaN
        assert raw.fault.kind in ("velocity_limit", "position_limit", "torque_divergence",
                                  "non_finite", "numerical_failure")


def test_nullspace_posture_impedance_keeps_the_panda_elbow():
    """Without the posture impedance the Panda's self-motion drifts (friction and the model
    error move it); with it the null-space posture error stays well below."""
    free = run_case(short_case(PANDA_WALL, "without_nn", 1.5, task={"nullspace": None}))
    held = run_case(short_case(PANDA_WALL, "without_nn", 1.5))
    a = free.metrics["max_nullspace_posture_error"]
    b = held.metrics["max_nullspace_posture_error"]
    assert b < 0.5 * a and b < 0.05
    assert "max_nullspace_posture_error" not in run_case(
        short_case(UR5_WALL, "without_nn", 0.05)).metrics   # a square task has no null space


def test_light_wrist_friction_refuses_an_unstable_integration_step():
    """0.01 rad/s Coulomb smoothing on the Panda's wrist decays faster than a 1 ms RK4 step
    can follow (the numerical limit cycle it causes is silent): refused, with the bound."""
    cfg = short_case(PANDA_WALL, "without_nn", 0.05, robot={"friction": {"smoothing_velocity":
                                                                         0.01}})
    with pytest.raises(hi.HybridImpedanceError, match=r"simulation.integration_step: 0.001 s "
                       r"is too long for explicit rk4.*stable only for steps <= ([0-9.e-]+) s"
                       ) as info:
        run_case(cfg)
    bound = float(str(info.value).split("<= ")[1].split(" s")[0])
    ok = short_case(PANDA_WALL, "without_nn", 0.05,
                    robot={"friction": {"smoothing_velocity": 0.01}},
                    simulation={"control_period": 0.001, "integration_step": 0.001 / np.ceil(
                        0.001 / bound)})
    assert run_case(ok).result.completed


def test_rk4_stability_limit():
    """The constant behind the check: |R(z)| = |1 + z + z²/2 + z³/6 + z⁴/24| crosses 1 at
    z ≈ −2.785 on the negative real axis."""
    def R(z):
        return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    assert abs(R(-2.78)) < 1 < abs(R(-2.79))
