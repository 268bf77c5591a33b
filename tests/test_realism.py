"""Issue 26's realism: other control periods through the whole loop, and the realism scenarios.

A run at 0.5 and 2 ms is the 1 ms run's physics up to the zero-order hold's first-order
error (checked against a 0.25 ms run, Richardson style); the four scenarios build on every
arm with what they promise, leave the controller alone, and run on the paper's arm.
"""

import numpy as np
import pytest
import yaml

from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.control.estimators import KinematicKalman
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.experiment.run import run_case
from hybrid_impedance.registry import SCENARIOS
from hybrid_impedance.schema.config import merge, parse_config
from hybrid_impedance.simulation.metrics import compute_metrics
from hybrid_impedance.studies.bench.scenarios import arm_facts, scenario_spec, variants
from hybrid_impedance.studies.bench.scenarios.rate import divisor_step

from .conftest import CONFIGS, PAPER, short_case

# --------------------------------------------------------------------------- control periods

PERIODS = (0.00025, 0.0005, 0.001, 0.002)
_RUNS: dict = {}


def _paper_at(dt: float):
    if dt not in _RUNS:
        case = short_case(PAPER, "without_nn", 3.0, simulation={
            "control_period": dt, "integration_step": min(dt, 0.001)})
        _RUNS[dt] = run_case(case).result
    return _RUNS[dt]


def _at(r, T: float) -> int:
    return int(round(T / (r.t[1] - r.t[0])))


def test_other_periods_reproduce_the_1ms_physics_to_first_order_in_dt():
    """|q_dt − q_fine| grows as dt − dt_fine (the zero-order hold is first order)."""
    fine = _paper_at(PERIODS[0])
    for T in (0.5, 1.0, 2.9):
        errs = []
        for dt in PERIODS[1:]:
            r = _paper_at(dt)
            assert r.completed and len(r) == round(3.0 / dt)
            errs.append(float(np.abs(r.q[_at(r, T)] - fine.q[_at(fine, T)]).max()))
        slopes = np.array(errs) / (np.array(PERIODS[1:]) - PERIODS[0])
        assert slopes.max() / slopes.min() < 1.25, (T, errs)  # 1 : 3 : 7 within 25 %
        assert errs[-1] < 1e-3                               # and small: 2 ms is not 1 ms + noise


def test_other_periods_reach_the_same_force_and_the_same_sums():
    ref = _paper_at(0.001)
    m_ref = compute_metrics(ref)
    for dt in (0.0005, 0.002):
        r = _paper_at(dt)
        assert abs(r.f_e[-1, 0] - ref.f_e[-1, 0]) < 1e-3    # the same 9.32 N at 3 s
        m = compute_metrics(r)
        # Σ e² · dt / 1 ms is one time integral: within what the hold's O(dt) moves it
        for key in ("sse_fe", "sse_pos", "sse_vel"):
            assert m[key] == pytest.approx(m_ref[key], rel=0.02), key
        assert m["samples"] == round(3.0 / dt)


def test_the_sums_at_1ms_are_the_papers_bit_for_bit():
    r = _paper_at(0.001)
    fe = r.f_e[:, r.force_mask] - r.f_d[:, r.force_mask]
    assert compute_metrics(r)["sse_fe"] == float(np.sum(fe ** 2))


# --------------------------------------------------------------------------- the scenarios

ARMS = ["paper", "ur5_wall", "panda_wall", "paper_mujoco"]
REALISM = ["delay", "actuator", "torque_noise", "rate"]
_ARMS: dict = {}


def _arm(name):
    if name not in _ARMS:
        path = CONFIGS / f"{name}.yaml"
        raw = yaml.safe_load(path.read_text())
        raw.pop("cases", None), raw.pop("compare", None)
        case = parse_config(raw, path.parent).base
        _ARMS[name] = raw, arm_facts(case), build_case(case)
    return _ARMS[name]


def _built(arm, name, **options):
    raw, facts, base = _arm(arm)
    out = []
    for v in variants(scenario_spec({"name": name, **options}), facts):
        case = parse_config(merge(raw, v.overrides), CONFIGS).base
        out.append((v, case, build_case(case)))
    return facts, base, out


def test_the_realism_scenarios_are_registered_in_order_with_their_docs():
    names = list(SCENARIOS.names())
    assert names[-4:] == REALISM
    for name in REALISM:
        spec = SCENARIOS.entry(name).spec
        assert spec.summary and "\n" not in spec.summary
        assert len((spec.__doc__ or "").split()) > 60, name


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("name", REALISM)
def test_each_realism_scenario_builds_on_every_arm_and_leaves_the_controller(arm, name):
    _, base, built = _built(arm, name)
    assert built
    for _v, _case, sc in built:
        np.testing.assert_array_equal(sc.gains.Kd, base.gains.Kd)
        np.testing.assert_array_equal(sc.gains.Md, base.gains.Md)
        np.testing.assert_allclose(sc.task.R_world_task, base.task.R_world_task, atol=1e-12)
        if name != "rate":
            np.testing.assert_array_equal(sc.reference.p, base.reference.p)
            assert sc.dt == base.dt


@pytest.mark.parametrize("arm", ["paper", "paper_mujoco"])
def test_delay_sets_both_sides_and_a_causal_estimator(arm):
    _, _, built = _built(arm, "delay")
    assert [v.label for v, _, _ in built] == ["1", "2", "3"]
    for v, case, sc in built:
        d = int(v.label)
        assert case.sensors.delay == d and case.plant.actuation.delay == d
        assert sc.plant.actuator.spec.delay == d
        assert v.values == {"delay": d, "loop_delay": 2 * d, "delay_s": d * sc.dt}
        assert type(sc.controller(NoCompensator(sc.task.m)).acceleration) is KinematicKalman
    _, _, [(v, case, _)] = _built(arm, "delay", values=[2], on="actuation")
    assert case.sensors.delay == 0 and case.plant.actuation.delay == 2
    assert v.values["loop_delay"] == 2


def test_actuator_and_torque_noise_set_the_plants_actuators():
    _, _, built = _built("paper", "actuator")
    assert [v.label for v, _, _ in built] == ["200", "50", "20"]
    assert [sc.plant.actuator.spec.bandwidth for _, _, sc in built] == [200.0, 50.0, 20.0]
    _, _, [(v, case, sc)] = _built("ur5_wall", "torque_noise")
    assert v.label == "0.5" and sc.plant.actuator.spec.noise == 0.5
    assert sc.plant.actuator.seed == case.seed


@pytest.mark.parametrize("arm", ARMS)
def test_rate_samples_the_same_reference_at_500hz_and_2khz(arm):
    _, base, built = _built(arm, "rate")
    assert [v.label for v, _, _ in built] == ["500", "2000"]
    for v, case, sc in built:
        assert sc.dt == pytest.approx(1.0 / v.values["rate"])
        sim = case.simulation
        h = sim.control_period / sim.substeps
        assert h <= base.dt / base.substeps + 1e-15            # never a coarser step
        mj = getattr(case.plant, "mujoco", None)
        if getattr(case.plant, "engine", "") == "mujoco":
            mj.steps_per_period(sim.control_period)               # a whole number of steps
        # the same reference function on the new grid
        for T in (0.5, 1.0):
            i, j = round(T / sc.dt), round(T / base.dt)
            np.testing.assert_allclose(sc.reference.p[i], base.reference.p[j], atol=1e-12)


def test_divisor_step():
    assert divisor_step(0.002, 0.001) == 0.001
    assert divisor_step(0.0005, 0.001) == 0.0005
    assert divisor_step(0.002, 0.0003) == pytest.approx(0.002 / 7)


@pytest.mark.parametrize("name", REALISM)
def test_each_realism_scenario_runs_on_the_papers_arm(name):
    raw, facts, _ = _arm("paper")
    for v in variants(scenario_spec(name), facts)[:1]:
        case = parse_config(merge(merge(raw, v.overrides), {"simulation": {"duration": 1.0}}),
                            CONFIGS).base
        sc = build_case(case)
        res = sc.run(NoCompensator(sc.task.m))
        assert res.completed and np.all(np.isfinite(res.f_e)), res.fault
        assert (res.tau_applied is not None) == (name != "rate")
