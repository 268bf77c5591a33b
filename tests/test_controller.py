"""The controller: identities between formulations and the target dynamics (eq 10–15)."""

import numpy as np
import pytest

from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.control.controller import HybridImpedanceController, ImpedanceGains
from hybrid_impedance.control.task import TaskSpace, frame_from_normal
from hybrid_impedance.experiment.run import build_case, run_case
from hybrid_impedance.schema.config import parse_config


def _perfect(paper_cfg):
    raw = dict(paper_cfg.raw)
    raw["estimate"] = {"mass_scale": 1.0, "com_scale": 1.0, "inertia_scale": 1.0}
    raw["robot"] = dict(raw["robot"], friction={"viscous": 0.0, "coulomb": 0.0})
    raw["cases"] = {"perfect": {}}
    return parse_config(raw).cases["perfect"]


def test_square_case_equals_paper_formula(puma, rng):
    """For a square J: J_tᵀ Λ̂ (ẍ* − J̇q̇) = M̂ J⁻¹ (ẍ* − J̇q̇) (eq 15 in joint space)."""
    task = TaskSpace(frame_from_normal([-1, 0, 0], [0, 0, 1]), [0.432, 0, 0], ("z",), ("x",))
    gains = ImpedanceGains.critically_damped([2.5, 2.5], [250, 250])
    ctrl = HybridImpedanceController(puma, task, gains, NoCompensator(2), 1e-3)
    for _ in range(5):
        q, dq = rng.uniform(-1, 1, 2) + [0, 1.5], rng.normal(0, 1, 2)
        st = puma.state(q, dq)
        ctrl.reset(st)
        w_e = np.r_[rng.normal(0, 5, 3), 0, 0, 0]
        out = ctrl.step(st, st.p_world_tool + [0, 0, 0.01], st.R_world_tool, np.zeros(6),
                        np.zeros(6), np.array([5.0, 0.0]), w_e)
        J_t = task.project(st.J)
        xdd = out.xdd_t + out.phi - task.project(st.Jdot_dq)
        tau_paper = st.M @ np.linalg.solve(J_t, xdd) + st.h + st.J.T @ w_e
        assert np.allclose(out.tau, tau_paper, rtol=1e-10, atol=1e-9)


def test_perfect_model_follows_target_dynamics(paper_cfg):
    """Without model error and friction, ẍ = ẍ_t at every sample: eq 10 and eq 12 hold."""
    cfg = _perfect(paper_cfg)
    run = run_case(cfg)
    r, sc = run.result, run.built
    robot = sc.robot
    g = sc.gains
    worst_10 = worst_12 = 0.0
    for k in range(0, len(r), 50):
        st = robot.state(r.q[k], r.dq[k])
        xdd = sc.task.project(st.J @ r.ddq[k] + st.Jdot_dq)   # exact task acceleration
        dx = r.dx[k]
        # eq 10 on the force axis: Md ẍ + Bd ẋ = f_d − f_e
        res10 = g.Md[0] * xdd[0] + g.Bd[0] * dx[0] - (r.f_d[k, 0] - r.f_e[k, 0])
        # eq 12 on the impedance axis with f_e = 0: Md ë + Bd ė + Kd e = 0
        edd = sc.task.project(sc.reference.a[k])[1] - xdd[1]
        res12 = g.Md[1] * edd + g.Bd[1] * r.de[k, 1] + g.Kd[1] * r.e[k, 1]
        worst_10, worst_12 = max(worst_10, abs(res10)), max(worst_12, abs(res12))
    assert worst_10 < 1e-8 and worst_12 < 1e-8
    # ε measures the mean acceleration over an interval: small, not exactly 0.
    assert np.abs(r.eps).max() < 0.05
    assert run.metrics["sse_pos"] < 1e-6


def test_model_error_breaks_target_dynamics(paper_cfg):
    """With the paper's +20 % error (and no NN) ε stays large: the test above can fail."""
    r = run_case(paper_cfg.cases["without_nn"]).result
    assert np.abs(r.eps[len(r) // 2:]).mean() > 0.5


def test_redundant_task_and_nullspace(puma, rng):
    """A 1-D task on a 2-joint arm: ẍ = ẍ* exactly, and null-space torques leave it alone."""
    from hybrid_impedance.control.controller import NullspaceGains

    task = TaskSpace(frame_from_normal([-1, 0, 0], [0, 0, 1]), [0.432, 0, 0], ("z",), ())
    gains = ImpedanceGains.critically_damped([2.5], [250])
    ns = NullspaceGains(np.array([0.0, 1.0]), np.array([50.0, 50.0]), np.array([5.0, 5.0]))
    plain = HybridImpedanceController(puma, task, gains, NoCompensator(1), 1e-3)
    posture = HybridImpedanceController(puma, task, gains, NoCompensator(1), 1e-3, nullspace=ns)
    for _ in range(5):
        q, dq = rng.uniform(-1, 1, 2) + [0, 1.5], rng.normal(0, 1, 2)
        st = puma.state(q, dq)
        w_e = np.r_[rng.normal(0, 5, 3), 0, 0, 0]
        outs = []
        for ctrl in (plain, posture):
            ctrl.reset(st)
            outs.append(ctrl.step(st, st.p_world_tool, st.R_world_tool, np.zeros(6),
                                  np.zeros(6), np.array([5.0]), w_e))
        J_t = task.project(st.J)
        Minv = np.linalg.inv(st.M)
        for out in outs:
            xdd = J_t @ Minv @ (out.tau - st.h - st.J.T @ w_e) + task.project(st.Jdot_dq)
            assert np.allclose(xdd, out.xdd_t, atol=1e-9)
        dtau = outs[1].tau - outs[0].tau
        assert np.linalg.norm(dtau) > 1e-3  # the posture term acts ...
        assert np.allclose(J_t @ Minv @ dtau, 0, atol=1e-10)  # ... only in the null space


def test_gain_validation():
    with pytest.raises(Exception, match="Md must be positive"):
        ImpedanceGains(np.array([0.0]), np.array([1.0]), np.array([1.0]))


def test_build_rejects_start_off_the_wall(paper_cfg):
    raw = dict(paper_cfg.raw)
    raw["wall"] = dict(raw["wall"], point=[0.5, 0, 0])
    raw["cases"] = {"c": {}}
    cfg = parse_config(raw).cases["c"]
    from hybrid_impedance.errors import TaskError

    with pytest.raises(TaskError, match="68.000 mm in front of the wall"):
        build_case(cfg)
