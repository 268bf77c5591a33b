"""Curved and stepped surfaces: eq 8–9 on the local tangent plane, against closed forms."""

import numpy as np
import pytest

from hybrid_impedance.errors import ParameterError
from hybrid_impedance.plants.environments import NO_FORCE, KelvinVoigtWall, MillsLockhorstWall
from hybrid_impedance.plants.surfaces import CylinderWall, SteppedWall

K1, K2, B = 1e4, 2e4, 100.0
ML = MillsLockhorstWall(np.zeros(3), [1.0, 0, 0], K1, K2, B)  # a template: its law


@pytest.mark.parametrize("concave", [False, True])
@pytest.mark.parametrize("angle", [0.0, 0.4, 2.0])
def test_the_cylinder_pushes_along_its_local_normal_with_eq_8(angle, concave):
    R, delta, xi = 0.3, 2e-3, 0.5e-3
    axis_point, axis = np.array([0.1, -0.2, 0.0]), np.array([0.0, 0.0, 1.0])
    u = np.array([np.cos(angle), np.sin(angle), 0.0])
    r = R + delta if concave else R - delta  # δ behind the surface, on either side
    p = axis_point + 0.05 * axis + r * u
    wall = CylinderWall(axis_point, 3 * axis, R, ML, concave=concave)
    F, ds = wall.force_and_rate(p, None, np.array([xi]))
    outward = -u if concave else u
    assert wall.penetration(p) == pytest.approx(delta, rel=1e-9)
    np.testing.assert_allclose(F, ((K1 + K2) * delta - K2 * xi) * outward, rtol=1e-9)
    np.testing.assert_allclose(ds, [K2 / B * (delta - xi)], rtol=1e-9)


def test_out_of_contact_the_cylinder_gives_no_force_and_relaxes():
    wall = CylinderWall(np.zeros(3), [0, 0, 1], 0.3, ML)
    F, ds = wall.force_and_rate(np.array([0.31, 0.0, 0.0]), None, np.array([1e-3]))
    assert F is NO_FORCE
    np.testing.assert_allclose(ds, [-K2 / B * 1e-3])
    assert wall.penetration(np.array([0.31, 0.0, 0.0])) == pytest.approx(-0.01)


def test_a_large_cylinder_is_its_tangent_plane():
    R = 1e4
    wall = CylinderWall(np.array([R, 0.0, 0.0]), [0, 1, 0], R, ML)  # touches x = 0
    plane = MillsLockhorstWall(np.zeros(3), np.array([-1.0, 0.0, 0.0]), K1, K2, B)
    p, s = np.array([1.5e-3, 0.2, 0.01]), np.array([1e-3])
    Fc, dsc = wall.force_and_rate(p, None, s)
    Fp, dsp = plane.force_and_rate(p, None, s)
    np.testing.assert_allclose(Fc, Fp, rtol=1e-5, atol=25 * 2 * 0.01 / R)  # normal tilt z/R
    np.testing.assert_allclose(dsc, dsp, rtol=1e-4)  # δ differs by z²/2R


def test_the_step_moves_the_plane_beyond_its_line():
    n, t = np.array([-1.0, 0.0, 0.0]), np.array([0.2, 0.0, 1.0])  # tangent made orthogonal
    wall = SteppedWall(np.array([0.432, 0.0, 0.0]), n, t, at=0.1, depth=2e-3, contact=ML)
    upper = MillsLockhorstWall(np.array([0.432, 0.0, 0.0]), n, K1, K2, B)
    lower = MillsLockhorstWall(np.array([0.434, 0.0, 0.0]), n, K1, K2, B)
    s = np.array([0.2e-3])
    for z, ref in ((0.05, upper), (0.0999, upper), (0.1, lower), (0.3, lower)):
        p = np.array([0.4335, 0.0, z])
        F, ds = wall.force_and_rate(p, None, s)
        Fr, dsr = ref.force_and_rate(p, None, s)
        np.testing.assert_array_equal(F, Fr)
        np.testing.assert_array_equal(ds, dsr)
        assert wall.penetration(p) == pytest.approx(ref.penetration(p))
    # pressing 1.5 mm into the upper plane is 0.5 mm short of the lower one: contact lost
    assert wall.force_and_rate(np.array([0.4335, 0.0, 0.2]), None, s)[0] is NO_FORCE


@pytest.mark.parametrize("make,message", [
    (lambda: CylinderWall(np.zeros(3), [0, 0, 1], -0.1, ML), "radius"),
    (lambda: CylinderWall(np.zeros(3), [0, 0, 0], 0.1, ML), "axis"),
    (lambda: SteppedWall(np.zeros(3), [1, 0, 0], [2, 0, 0], 0.1, 1e-3, ML), "tangent"),
    (lambda: SteppedWall(np.zeros(3), [1, 0, 0], [0, 0, 1], 0.1, 1e-3, "wall"), "contact"),
])
def test_bad_surfaces_are_refused_by_name(make, message):
    with pytest.raises(ParameterError, match=message):
        make()


def test_a_spring_damper_cylinder_uses_the_velocity_along_its_normal():
    kv = KelvinVoigtWall(np.zeros(3), [1.0, 0, 0], K=1e4, B=50.0)
    wall = CylinderWall(np.zeros(3), [0, 0, 1], 0.2, kv)
    assert wall.uses_velocity and wall.n_states == 0
    p, v = np.array([0.0, 0.199, 0.0]), np.array([0.3, -0.01, 0.0])  # 1 mm deep, moving in
    F, _ = wall.force_and_rate(p, v, np.zeros(0))
    # f = K d + B ḋ with ḋ = −n·v = 0.01 m/s, along n = +y
    np.testing.assert_allclose(F, [0.0, 1e4 * 1e-3 + 50.0 * 0.01, 0.0], rtol=1e-9)


def _press(plant, robot, q0, steps=300):
    """Hold a press along world x with 8 N and return the last reading."""
    J = robot.tool_jacobian(q0)[:3]
    for _ in range(steps):
        meas = plant.sense()
        st = robot.state(meas.q, meas.dq)
        plant.advance(st.h + J.T @ np.array([8.0, 0, 0]) - 5.0 * meas.dq, 1e-3)
    return plant.sense(), robot.state(meas.q, meas.dq)


def test_mujoco_cylinder_and_step_press_as_their_plane_does(puma):
    """A held press on a cylinder and on a step in MuJoCo: K d + B ḋ along the local normal."""
    from hybrid_impedance.plants.mujoco import MujocoPlant
    from hybrid_impedance.robot import Friction

    q0 = np.array([-1.0, 2.0])
    p = puma.tool_pose(q0).translation
    kv = KelvinVoigtWall(np.zeros(3), [1.0, 0, 0], K=1e4, B=100.0)
    R = 0.2  # axis along y, 1 mm inside the tool's start: the normal at the tool is -x
    surfaces = {
        "cylinder": CylinderWall(p + [R + 0.001, 0, 0], [0, 1, 0], R, kv),
        "step": SteppedWall(p + [0.001, 0, 0], [-1, 0, 0], [0, 0, 1], at=-0.05, depth=0.0,
                            contact=kv),
    }
    for name, wall in surfaces.items():
        plant = MujocoPlant(puma, Friction.none(2), wall)
        plant.reset(q0, np.zeros(2))
        meas, st = _press(plant, puma, q0)
        d = wall.penetration(st.p_world_tool)
        point, n = wall.tangent_plane(st.p_world_tool)
        ddot = -n @ (st.J[:3] @ meas.dq)
        assert meas.contact, name
        np.testing.assert_allclose(-meas.wrench[:3], (1e4 * d + 100.0 * ddot) * n, atol=0.05,
                                   err_msg=name)
        assert 5.0 < meas.wrench[0] < 9.0, name  # pressing on the surface along +x


def test_mujoco_refuses_what_it_cannot_model(puma):
    from hybrid_impedance.plants.mujoco import MujocoPlant
    from hybrid_impedance.robot import Friction

    kv = KelvinVoigtWall(np.zeros(3), [1.0, 0, 0], K=1e4, B=100.0)
    for wall, message in ((CylinderWall(np.zeros(3), [0, 1, 0], 0.2, ML), "spring-damper"),
                          (CylinderWall(np.zeros(3), [0, 1, 0], 0.2, kv, concave=True),
                           "concave")):
        with pytest.raises(ParameterError, match=message):
            MujocoPlant(puma, Friction.none(2), wall)


# ---- the YAML sections: wall.model cylinder and stepped

def _paper_with_wall(wall, frame=True, **top):
    import yaml

    from hybrid_impedance.schema.config import parse_config

    from .conftest import PAPER

    raw = yaml.safe_load(PAPER.read_text())
    raw.pop("cases"), raw.pop("compare")
    raw["wall"] = wall
    if frame:  # the paper's task frame: z into the wall (+x), x up (+z)
        raw["task"]["frame"] = {"rotation": [[0, 0, 1], [0, -1, 0], [1, 0, 0]],
                                "position": [0.432, 0, 0]}
    raw["simulation"]["duration"] = 0.05
    for k, v in top.items():
        raw[k] = v
    return parse_config(raw, PAPER.parent).base


CYL = {"model": "cylinder", "point": [1.432, 0, 0], "axis": [0, 1, 0], "radius": 1.0,
       "Ke1": K1, "Ke2": K2, "Be": B}
STEP = {"model": "stepped", "point": [0.432, 0, 0], "normal": [-1, 0, 0], "tangent": [0, 0, 1],
        "at": 0.2, "depth": 0.002, "law": "kelvin_voigt", "K": 1e4, "B": 100.0,
        "contact_offset": 0.001, "friction": 0.3}


def _same(a, b):
    assert type(a) is type(b)
    for k, v in vars(a).items():
        w = getattr(b, k)
        if hasattr(v, "__dataclass_fields__"):
            _same(v, w)
        else:
            np.testing.assert_array_equal(v, w, err_msg=k)


def test_yaml_cylinder_and_step_build_what_the_constructors_build():
    from hybrid_impedance.experiment.build import build_case

    sc = build_case(_paper_with_wall(CYL))
    _same(sc.environment, CylinderWall(np.array([1.432, 0, 0]), [0, 1, 0], 1.0,
                                       MillsLockhorstWall(np.zeros(3), [0, 0, 1], K1, K2, B)))
    sc = build_case(_paper_with_wall(STEP, frame=False))
    kv = KelvinVoigtWall(np.zeros(3), [0, 0, 1], 1e4, 100.0, 0.001, 0.3)
    _same(sc.environment, SteppedWall(np.array([0.432, 0, 0]), [-1, 0, 0], [0, 0, 1], 0.2,
                                      0.002, kv))
    # without task.frame the step's plane gives the frame, as a plane wall's does
    np.testing.assert_allclose(sc.task.R_world_task, [[0, 0, 1], [0, -1, 0], [1, 0, 0]],
                               atol=1e-12)


@pytest.mark.parametrize("wall", [CYL, {**STEP, "friction": 0.0}], ids=["cylinder", "stepped"])
@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_yaml_surfaces_run_on_both_engines(wall, engine):
    from hybrid_impedance.control.compensators import NoCompensator
    from hybrid_impedance.experiment.build import build_case

    if engine == "mujoco":  # MuJoCo's contact is the spring-damper
        wall = {k: v for k, v in wall.items() if k not in ("Ke1", "Ke2", "Be")} | \
            {"law": "kelvin_voigt", "K": 1e4, "B": 100.0}
    plant = {"engine": engine, "mujoco": {"timestep": 0.00025}}
    sc = build_case(_paper_with_wall(wall, plant=plant))
    res = sc.run(NoCompensator(sc.task.m))
    assert res.completed and len(res) == 50


@pytest.mark.parametrize("change, key", [
    ({"radiu": 1.0}, "wall.radiu: unknown key"),
    ({"K": 1e4}, "wall.K: is not a parameter of law mills_lockhorst"),
    ({"Be": None}, "wall.Be: required key is missing"),
    ({"law": "hertz"}, "wall.law:"),
    ({"radius": -1.0}, "wall.radius:"),
    ({"axis": [0, 1]}, "wall.axis:"),
    ({"axis": [0, 0, 0]}, "wall.axis:"),
    ({"friction": 0.3}, "wall.friction:"),
])
def test_bad_surface_keys_are_one_line_naming_the_key(change, key):
    from hybrid_impedance.errors import ConfigError
    from hybrid_impedance.experiment.build import build_case

    wall = {k: v for k, v in (CYL | change).items() if v is not None}
    with pytest.raises(ConfigError) as err:
        build_case(_paper_with_wall(wall))
    assert str(err.value).startswith(key) and "\n" not in str(err.value), str(err.value)


def test_bad_step_keys_name_the_key():
    from hybrid_impedance.errors import ConfigError
    from hybrid_impedance.experiment.build import build_case

    for change, key in (({"tangent": [-2, 0, 0]}, "wall.tangent:"), ({"at": None}, "wall.at:"),
                        ({"law": "mills_lockhorst"}, "wall.Ke1: required key is missing")):
        wall = {k: v for k, v in (STEP | change).items() if v is not None}
        with pytest.raises(ConfigError) as err:
            build_case(_paper_with_wall(wall))
        assert str(err.value).startswith(key) and "\n" not in str(err.value), str(err.value)
