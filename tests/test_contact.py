"""A tool started off the wall: slow approach (eq 10's damping), contact, no impact
spike beyond what the energy of the approach allows, then force tracking.

The bounds (derived in docs/robustness.md) hold for the ideal closed loop, so the
first test runs the paper's task with a perfect model and no friction: then the
force axis obeys eq 10, M_d ẍ + B_d ẋ = f_d − f_e, exactly at each sample.

* Approach: out of contact f_e = 0 and f_d rises from 0, so ẋ ≤ f_d(t) / B_d.
* Impact: with the wall's storage W = ½K_e1 δ² + ½K_e2 (δ − x_i)², the function
  V = ½ M_d ẋ² + W − f_d δ decreases while f_d does not (dV/dt = −B_d ẋ² −
  B_e ẋ_i² − ḟ_d δ), so from contact at speed v_c:
  f_e ≤ f_d + √((K_e1 + K_e2)(M_d v_c² + f_d² / K_e1)).
"""

import numpy as np
import pytest
import yaml

from hybrid_impedance.experiment.run import run_case
from hybrid_impedance.schema.config import parse_config

from .conftest import PAPER, PUMA

STANDOFF = 0.01  # m
MD, BD, KE1, KE2, F_MAX = 2.5, 50.0, 1e4, 1e4, 10.0  # the paper's values


def standoff_case(perfect: bool, name: str):
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    cfg["task"]["start"]["standoff"] = STANDOFF
    if perfect:
        cfg["estimate"] = {"mass_scale": 1.0, "com_scale": 1.0, "inertia_scale": 1.0}
        cfg["robot"]["friction"] = {"viscous": 0.0, "coulomb": 0.0}
    return parse_config(cfg, PAPER.parent).cases[name]


@pytest.fixture(scope="module")
def ideal():
    return run_case(standoff_case(True, "without_nn")).result


def contact_index(r) -> int:
    made = [e for e in r.events if e.kind == "contact_made"]
    assert len(made) == 1, [(e.kind, e.t) for e in r.events]
    assert not any(e.kind == "contact_lost" for e in r.events)  # no bounce
    return int(np.searchsorted(r.t, made[0].t))


def test_tool_starts_at_the_standoff(ideal):
    assert ideal.penetration[0] == pytest.approx(-STANDOFF, abs=1e-9)
    assert ideal.f_contact[0] == 0.0


def test_approach_speed_is_bounded_by_eq_10_damping(ideal):
    k = contact_index(ideal)
    v, fd = ideal.dx[:k, 0], ideal.f_d[:k, 0]
    assert np.all(ideal.f_contact[:k] == 0) and ideal.f_contact[k] > 0
    assert np.all(v <= fd / BD + 1e-9)
    assert np.all(v >= -1e-9)  # and it does approach
    # the tool covers the standoff while the force reference is still rising
    assert 0.5 < ideal.t[k] < 2.0


def test_no_impact_spike_beyond_the_energy_bound(ideal):
    k = contact_index(ideal)
    v_c = ideal.dx[k - 1, 0]
    fe, fd = ideal.f_contact[k:], ideal.f_d[k:, 0]
    bound = fd + np.sqrt((KE1 + KE2) * (MD * v_c**2 + fd**2 / KE1))
    # 0.1 N (1 % of the force) for the sampled loop and held torque
    assert np.all(fe <= bound + 0.01 * F_MAX)
    # the bound is not vacuous: the impact does overshoot f_d, by less than it allows
    over = fe - fd
    assert 1.0 < over.max() < (bound - fd).max()
    # and a priori, from v_c ≤ f_max / B_d alone
    assert fe.max() <= F_MAX * (1 + np.sqrt((KE1 + KE2) * (MD / BD**2 + 1 / KE1)))


def test_force_is_tracked_after_contact(ideal):
    err = ideal.f_contact - ideal.f_d[:, 0]
    assert np.sqrt(np.mean(err[-1000:] ** 2)) < 0.05
    assert abs(err[-1]) < 0.01


def test_with_model_error_the_network_makes_contact_and_tracks():
    # the paper's 20 % model error and friction, with the network trained off-line
    r = run_case(standoff_case(False, "with_nn")).result
    assert r.completed
    k = contact_index(r)
    assert r.penetration[0] == pytest.approx(-STANDOFF, abs=1e-9) and 0.5 < r.t[k] < 2.0
    err = r.f_contact - r.f_d[:, 0]
    assert np.sqrt(np.mean(err[-1000:] ** 2)) < 0.05
    assert np.max(r.f_contact) < 1.5 * F_MAX


def test_standoff_and_limits_survive_the_api_round_trip():
    # ContactExperiment -> its hic-run config -> the same Case: the same settings
    import yaml

    import hybrid_impedance as hi
    from hybrid_impedance.experiment.run import build_case
    from hybrid_impedance.schema.config import dump_resolved

    cfg = standoff_case(True, "without_nn")
    tk, limits = cfg.task, hi.Limits(torque=[150.0, 80.0], velocity_factor=1.5,
                                     position_margin=None)
    arm = hi.load_urdf(cfg.robot.urdf, cfg.robot.tool_frame)
    exp = hi.ContactExperiment(
        robot=hi.Robot.of(arm, cfg.robot.friction),
        wall=hi.Wall(point=cfg.wall.point, normal=cfg.wall.normal, tangent=cfg.wall.tangent,
                     Ke1=cfg.wall.Ke1, Ke2=cfg.wall.Ke2, Be=cfg.wall.Be),
        task=hi.Task(force_axes=tk.force_axes, impedance_axes=tk.impedance_axes, Md=tk.Md,
                     Kd=tk.Kd, Bd=tk.Bd, start=hi.Start(tk.start.position,
                                                       standoff=tk.start.standoff),
                     seed_posture=tk.seed_posture, force=tk.force,
                     motion=hi.Line(tk.motion.end, tk.motion.duration, check_reachable=False)),
        simulation=hi.Simulation(duration=cfg.simulation.duration, limits=limits,
                                 torque_limit="saturate"),
        estimate=cfg.estimate)
    spec = exp.spec({"c": hi.NoCompensation()})
    back = parse_config(yaml.safe_load(dump_resolved(spec)), PAPER.parent).cases["c"]
    assert back.task.start.standoff == STANDOFF and back.simulation.torque_limit == "saturate"
    assert list(back.simulation.limits.torque) == [150.0, 80.0]
    assert (back.simulation.limits.velocity_factor, back.simulation.limits.position_margin) \
        == (1.5, None)
    assert back.task.motion.check_reachable is False
    assert back.model_dump() == exp.case.model_copy(update={"name": "c"}).model_dump()
    a, b = exp.built(), build_case(back)
    np.testing.assert_array_equal(a.q0, b.q0)
    np.testing.assert_array_equal(a.limits.tau_limit, [150.0, 80.0])
    np.testing.assert_array_equal(a.limits.dq_max, b.limits.dq_max)
