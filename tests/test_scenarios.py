"""The benchmark's scenarios: every one validates and builds on every arm, with the geometry
it promises and the controller's task frame untouched; the paper's arm runs each to the end."""

import math

import numpy as np
import pytest
import yaml

from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.errors import ConfigError
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.plants.environments import KelvinVoigtWall, MillsLockhorstWall
from hybrid_impedance.plants.surfaces import CylinderWall, SteppedWall
from hybrid_impedance.registry import SCENARIOS
from hybrid_impedance.schema.config import merge, parse_config
from hybrid_impedance.studies.bench.scenarios import arm_facts, scenario_spec, variants

from .conftest import CONFIGS

ARMS = ["paper", "ur5_wall", "panda_wall"]
NAMES = ["paper", "stiffness", "offset", "inclined", "curved", "friction", "payload",
         "recontact", "sensing"]
_ARMS: dict = {}


def _arm(name):
    """(the arm config's base case as YAML form, its facts, its built base scenario)."""
    if name not in _ARMS:
        path = CONFIGS / f"{name}.yaml"
        raw = yaml.safe_load(path.read_text())
        raw.pop("cases", None), raw.pop("compare", None)
        case = parse_config(raw, path.parent).base
        _ARMS[name] = raw, arm_facts(case), build_case(case)
    return _ARMS[name]


def _case(arm, overrides, **extra):
    raw, _, _ = _arm(arm)
    return parse_config(merge(merge(raw, overrides), extra), CONFIGS).base


def _built(arm, scenario, **options):
    _, facts, base = _arm(arm)
    out = [(v, build_case(_case(arm, v.overrides)))
           for v in variants(scenario_spec({"name": scenario, **options}), facts)]
    return facts, base, out


def test_every_scenario_is_registered_with_a_summary_and_a_docstring():
    assert set(NAMES) <= set(SCENARIOS.names())
    for name in NAMES:
        spec = SCENARIOS.entry(name).spec
        assert spec.summary and "\n" not in spec.summary, name
        assert name == "paper" or len((spec.__doc__ or "").split()) > 30, name


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("name", NAMES)
def test_each_scenario_validates_builds_and_keeps_the_controllers_frame(arm, name):
    facts, base, built = _built(arm, name)
    assert built
    for _v, sc in built:
        np.testing.assert_allclose(sc.task.R_world_task, base.task.R_world_task, atol=1e-12)
        np.testing.assert_allclose(sc.task.p_world_task, base.task.p_world_task, atol=1e-12)
        # gains and references untouched (offset moves the wall, not the reference)
        np.testing.assert_array_equal(sc.gains.Kd, base.gains.Kd)
        np.testing.assert_allclose(sc.reference.p, base.reference.p, atol=1e-12)
        np.testing.assert_array_equal(sc.reference.f_d, base.reference.f_d)


@pytest.mark.parametrize("arm", ARMS)
def test_offset_wall_is_5_mm_times_scale_behind_the_start(arm):
    facts, _, [(v, sc)] = _built(arm, "offset")
    wall = sc.environment
    np.testing.assert_allclose(wall.normal, facts.normal, atol=1e-12)
    assert wall.penetration(facts.p_start) == pytest.approx(-5e-3 * facts.scale, abs=1e-12)
    # the tool starts at the reference's start, in free space (not checked on the wall)
    assert wall.penetration(sc.robot.tool_pose(sc.q0).translation) == \
        pytest.approx(-5e-3 * facts.scale, abs=1e-6)


@pytest.mark.parametrize("arm", ARMS)
def test_inclined_normal_is_15_degrees_off_and_recedes_along_the_slide(arm):
    facts, _, [(v, sc)] = _built(arm, "inclined")
    wall = sc.environment
    angle = math.degrees(math.acos(np.clip(wall.normal @ facts.normal, -1, 1)))
    assert angle == pytest.approx(15.0, abs=1e-9)
    assert abs(np.cross(facts.normal, facts.slide) @ wall.normal) < 1e-12  # about n x s
    assert wall.penetration(facts.p_start) == pytest.approx(0.0, abs=1e-12)
    x = 0.1
    assert wall.penetration(facts.p_start + x * facts.slide) == \
        pytest.approx(-x * math.sin(math.radians(15)), abs=1e-12)  # recedes


@pytest.mark.parametrize("arm", ARMS)
def test_curved_normal_starts_as_the_plane_and_turns_20_degrees_over_the_slide(arm):
    facts, _, [(v, sc)] = _built(arm, "curved")
    wall = sc.environment
    assert isinstance(wall, CylinderWall) and not wall.concave
    point, n0 = wall.tangent_plane(facts.p_start)
    np.testing.assert_allclose(n0, facts.normal, atol=1e-12)
    assert wall.penetration(facts.p_start) == pytest.approx(0.0, abs=1e-12)
    # the surface point at the slide's end (along the slide: L; pressed along -n)
    R, L = wall.radius, facts.slide_length
    assert R == pytest.approx(L / math.sin(math.radians(20)))
    end = wall.point + R * (math.cos(math.radians(20)) * facts.normal
                            + math.sin(math.radians(20)) * facts.slide)
    assert (end - facts.p_start) @ facts.slide == pytest.approx(L, abs=1e-12)
    assert wall.penetration(end) == pytest.approx(0.0, abs=1e-12)
    _, n1 = wall.tangent_plane(end)
    assert math.degrees(math.acos(n1 @ facts.normal)) == pytest.approx(20.0, abs=1e-9)
    assert isinstance(wall.contact, MillsLockhorstWall)


@pytest.mark.parametrize("arm", ARMS)
def test_recontact_step_is_at_half_the_slide_and_2_mm_deep(arm):
    facts, _, [(v, sc)] = _built(arm, "recontact")
    wall = sc.environment
    assert isinstance(wall, SteppedWall)
    half = 0.5 * facts.slide_length
    assert wall.at == pytest.approx(half)
    assert wall.penetration(facts.p_start) == pytest.approx(0.0, abs=1e-12)
    assert wall.penetration(facts.p_start + (half - 1e-6) * facts.slide) == \
        pytest.approx(0.0, abs=1e-12)
    assert wall.penetration(facts.p_start + (half + 1e-6) * facts.slide) == \
        pytest.approx(-2e-3, abs=1e-12)


@pytest.mark.parametrize("arm", ARMS)
def test_stiffness_variants(arm):
    facts, base, built = _built(arm, "stiffness")
    # 1e4 N/m is every shipped arm's own wall: the paper scenario's run, not repeated
    assert base.environment.Ke1 == 1e4
    assert [v.label for v, _ in built] == ["1e+03", "1e+05", "1e+06"]
    for (v, sc), k in zip(built, (1e3, 1e5, 1e6), strict=True):
        assert v.values == {"stiffness": k}
        assert sc.environment.Ke1 == sc.environment.Ke2 == k
        assert sc.environment.Be == base.environment.Be
        # the step follows the wall's state (lambda h <= 1 on our plant), never the gains
        assert sc.environment.Ke2 / sc.environment.Be * sc.dt / sc.substeps \
            <= 1.0 + 1e-9
    assert built[-1][1].substeps == 10 and built[0][1].substeps == base.substeps


@pytest.mark.parametrize("arm", ARMS)
def test_friction_switches_to_mujoco_with_the_walls_spring_and_mu(arm):
    facts, base, [(v0, sc0), (v, sc)] = _built(arm, "friction")
    assert SCENARIOS.entry("friction").spec.engine == "mujoco"
    assert v.overrides["plant"]["engine"] == "mujoco"
    assert type(sc.plant).__name__ == "MujocoPlant"
    wall = sc.environment
    assert isinstance(wall, KelvinVoigtWall) and wall.friction == 0.3
    # the mu = 0 control: the same engine, contact law and wall, without friction
    assert (v0.label, v.label) == ("mu0", "mu0.3") and v0.values == {"mu": 0.0}
    assert type(sc0.plant).__name__ == "MujocoPlant" and sc0.environment.friction == 0.0
    assert (sc0.environment.K, sc0.environment.B) == (wall.K, wall.B)
    assert wall.K == base.environment.Ke1 and wall.B == base.environment.Be
    np.testing.assert_allclose(wall.normal, base.environment.normal)
    case = _case(arm, v.overrides)
    assert case.plant.mujoco.timestep == 0.00025 and case.plant.mujoco.integrator == "rk4"


@pytest.mark.parametrize("arm", ARMS)
def test_payload_is_10_percent_of_the_moving_links_at_half_the_run(arm):
    _, facts, base = _arm(arm)
    model = base.robot.model
    links = sum(model.inertias[i].mass for i in range(1, model.njoints))
    [v] = variants("payload", facts)
    assert v.overrides == {"payload": {"mass": pytest.approx(0.1 * links, rel=1e-12),
                                       "at": pytest.approx(0.5 * facts.duration)}}
    sc = build_case(_case(arm, v.overrides))
    assert sc.payload is not None and sc.payload.mass == pytest.approx(0.1 * links, rel=1e-12)


def test_sensing_sets_the_three_sensors():
    _, _, [(v, sc)] = _built("paper", "sensing")
    s = sc.sensors
    assert s.force.noise == 0.1 and s.encoder.counts_per_rev == 2 ** 18
    assert s.encoder.velocity == "finite_difference"
    assert s.acceleration.estimator == "kalman"


def test_a_scenario_that_cannot_apply_says_why():
    raw, facts, _ = _arm("paper")
    cyl = {"model": "cylinder", "point": [1.432, 0, 0], "axis": [0, 1, 0], "radius": 1.0,
           "Ke1": 1e4, "Ke2": 1e4, "Be": 100.0}
    frame = {"rotation": [[0, 0, 1], [0, -1, 0], [1, 0, 0]], "position": [0.432, 0, 0]}
    case = parse_config(merge(raw, {"wall": cyl, "task": {"frame": frame}}), CONFIGS).base
    from dataclasses import replace
    curved_arm = replace(facts, case=case)
    for name in ("stiffness", "offset", "inclined", "curved", "friction", "recontact"):
        with pytest.raises(ConfigError, match=f"wall: scenario '{name}' transforms a plane"):
            variants(name, curved_arm)
    held = replace(facts, slide_length=0.0)
    with pytest.raises(ConfigError, match="does not slide"):
        variants("recontact", held)
    [v] = variants("curved", held)  # a documented default radius instead
    assert v.values["radius"] == pytest.approx(0.5)
    with pytest.raises(ConfigError, match="turn_deg"):
        scenario_spec({"name": "curved", "turn_deg": 95})


def _run(name, duration=2.2, **options):
    raw, facts, _ = _arm("paper")
    [v, *_] = variants(scenario_spec({"name": name, **options}), facts)
    sc = build_case(_case("paper", v.overrides, simulation={"duration": duration}))
    return sc.run(NoCompensator(sc.task.m))


@pytest.mark.parametrize("name", ["stiffness", "inclined", "curved", "friction", "recontact",
                                  "sensing", "payload"])
def test_each_scenario_runs_to_the_end_on_the_papers_arm(name):
    res = _run(name)
    assert res.completed and res.fault is None, res.fault
    assert np.all(np.isfinite(res.f_e))


def test_the_stiffest_wall_runs_to_the_end_on_its_shorter_step():
    res = _run("stiffness", values=[1e6])  # at 1 ms it ended non_finite at 2.0 s
    assert res.completed and res.fault is None, res.fault


def test_offset_approaches_in_free_space_then_makes_contact():
    res = _run("offset")
    assert res.completed
    assert np.all(res.f_contact[:100] == 0.0)  # 0.1 s of free space
    made = [e for e in res.events if e.kind == "contact_made"]
    assert made and res.f_contact.max() > 5.0
