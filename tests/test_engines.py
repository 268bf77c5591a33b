"""The MuJoCo plant against ours: model terms, the paper's task, 6-D arms, bad input.

MuJoCo is a core dependency: these tests fail (they do not skip) without it.
"""

import copy
import json

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml

from hybrid_impedance.cli import main
from hybrid_impedance.errors import ConfigError, ParameterError, SimulationFault
from hybrid_impedance.experiment.run import run_case
from hybrid_impedance.plants import (
    Measurement,
    MujocoOptions,
    PinocchioPlant,
    Plant,
    PlantStep,
    make_plant,
)
from hybrid_impedance.plants.environments import FreeSpace, KelvinVoigtWall
from hybrid_impedance.plants.mujoco import MujocoPlant
from hybrid_impedance.robot import Friction, load_urdf
from hybrid_impedance.schema.config import parse_config

from .conftest import CONFIGS, PANDA_WALL, PUMA, UR5_WALL

PAPER_MUJOCO = CONFIGS / "paper_mujoco.yaml"


def _raw(path):
    raw = yaml.safe_load(path.read_text())
    raw.pop("compare", None)
    return raw


def _kelvin_voigt(raw: dict) -> dict:
    """The config with its Mills–Lockhorst wall as a Kelvin–Voigt wall, K = Ke1, B = Be."""
    w = raw["wall"]
    if w.get("model") != "kelvin_voigt":
        raw["wall"] = {"model": "kelvin_voigt", "point": w["point"], "normal": w["normal"],
                       "tangent": w.get("tangent"), "K": w["Ke1"], "B": w["Be"]}
    return raw


def _runs(raw: dict, path) -> dict:
    cfg = parse_config(raw, path.parent, name=path.stem)
    cache: dict = {}
    return {name: run_case(case, cache=cache) for name, case in cfg.cases.items()}


# ---------------------------------------------------------------- model terms


@pytest.mark.parametrize("arm_name", ["puma", "ur5", "panda"])
def test_model_terms_of_both_engines_agree(arm_name, request, rng):
    robot = load_urdf(PUMA, "tool") if arm_name == "puma" else request.getfixturevalue(arm_name)
    n = robot.n
    plant = MujocoPlant(robot, Friction.none(n), FreeSpace())
    m, d = plant.model, plant.data
    for _ in range(3):
        q, dq = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.0, 1.0, n)
        plant.reset(q, dq)
        mujoco.mj_forward(m, d)
        M = np.zeros((n, n))
        mujoco.mj_fullM(m, d, M)
        st = robot.state(q, dq)
        scale = np.abs(st.M).max()
        assert np.abs(M - st.M).max() <= 1e-10 * scale
        # C q̇ + g: MuJoCo's bias force
        assert np.allclose(d.qfrc_bias, st.h, rtol=0, atol=1e-10 * max(1.0, np.abs(st.h).max()))
        g = pin.computeGeneralizedGravity(robot.model, robot.data, q)
        plant.reset(q, np.zeros(n))
        mujoco.mj_forward(m, d)
        assert np.allclose(d.qfrc_bias, g, atol=1e-10 * max(1.0, np.abs(g).max()))
        # the tool: position and the world-aligned Jacobian at the tool point
        jp, jr = np.zeros((3, n)), np.zeros((3, n))
        mujoco.mj_jacSite(m, d, jp, jr, plant._site)
        assert np.allclose(d.site_xpos[plant._site], st.p_world_tool, atol=1e-12)
        assert np.allclose(np.vstack([jp, jr]), st.J, atol=1e-10)
        R = d.site_xmat[plant._site].reshape(3, 3)
        assert np.allclose(R, st.R_world_tool, atol=1e-12)


def test_locked_joints_are_welded_where_pinocchio_locks_them(panda):
    # lock the Panda's first joint at 0.7 rad: both engines must place the tool alike
    from hybrid_impedance.robot import example_robot_data_path

    urdf = example_robot_data_path("panda_description/urdf/panda.urdf")
    full = load_urdf(urdf, "panda_hand_tcp")
    q_lock = pin.neutral(full.model)
    q_lock[0] = 0.7
    robot = load_urdf(urdf, "panda_hand_tcp", locked_joints=["panda_joint1",
                                                             "panda_finger_joint1",
                                                             "panda_finger_joint2"],
                      q_lock=q_lock)
    plant = MujocoPlant(robot, Friction.none(robot.n), FreeSpace())
    q = np.array([-0.5, 0.3, -2.0, 0.2, 1.5, 0.4])
    plant.reset(q, np.zeros(6))
    mujoco.mj_forward(plant.model, plant.data)
    assert np.allclose(plant.data.site_xpos[plant._site], robot.tool_pose(q).translation,
                       atol=1e-12)


# ------------------------------------------------------------ the Kelvin–Voigt wall


def test_kelvin_voigt_wall_closed_form():
    wall = KelvinVoigtWall([0.5, 0, 0], [-2.0, 0, 0], K=1e4, B=100.0, offset=0.002)
    p = np.array([0.501, 0.0, 0.3])                  # 1 mm behind, + 2 mm offset
    F, ds = wall.force_and_rate(p, np.array([0.01, 0, 0]), np.zeros(0))
    assert ds.shape == (0,)
    assert np.allclose(F, [-(1e4 * 0.003 + 100.0 * 0.01), 0, 0])   # K d + B ḋ, outward
    assert wall.penetration(p) == pytest.approx(0.001)
    # pulling away fast enough: the wall does not pull
    F, _ = wall.force_and_rate(p, np.array([-1.0, 0, 0]), np.zeros(0))
    assert not F.any()
    # 2.5 mm in front: out of reach even with the offset
    F, _ = wall.force_and_rate(np.array([0.4975, 0, 0]), np.zeros(3), np.zeros(0))
    assert not F.any()


def test_mujoco_contact_is_the_kelvin_voigt_law(puma):
    """A held press: MuJoCo's normal force against K d + B ḋ of the same state."""
    q0 = np.array([-1.0, 2.0])
    p = puma.tool_pose(q0).translation
    wall = KelvinVoigtWall(p + [0.001, 0, 0], [-1, 0, 0], 1e4, 100.0)
    plant = MujocoPlant(puma, Friction.none(2), wall)
    plant.reset(q0, np.zeros(2))
    J = puma.tool_jacobian(q0)[:3]
    for k in range(300):
        meas = plant.sense()
        st = puma.state(meas.q, meas.dq)
        tau = st.h + J.T @ np.array([8.0, 0, 0]) - 5.0 * meas.dq
        if k > 50:
            d = wall.penetration(st.p_world_tool)
            ddot = -wall.normal @ (st.J[:3] @ meas.dq)
            assert meas.contact
            assert meas.wrench[0] == pytest.approx(1e4 * d + 100.0 * ddot, abs=0.02)
            assert np.allclose(meas.tau_contact, J.T @ -meas.wrench[:3], atol=0.05)
        plant.advance(tau, 1e-3)
    assert 5.0 < meas.wrench[0] < 9.0  # pressing (still settling along the wall)


def test_pinocchio_plant_refuses_surface_friction(puma):
    from hybrid_impedance.experiment.build import build_case

    from .conftest import short_case

    wall = KelvinVoigtWall([0.4, 0, 0], [-1, 0, 0], 1e4, 100.0, friction=0.3)
    # the core names its own parameter, the builder the config key
    with pytest.raises(ParameterError, match="^friction: the pinocchio plant's walls are "
                       "frictionless") as exc:
        PinocchioPlant(puma, Friction.none(2), wall)
    assert exc.value.key == "friction"
    case = short_case(PAPER_MUJOCO, "with_nn", 0.01, plant={"engine": "pinocchio"},
                      wall={"friction": 0.3})
    with pytest.raises(ConfigError, match="wall.friction"):
        build_case(case)


# ------------------------------------------------------------ the user's own plant


class Delayed(Plant):
    """A user's plant: ours, with the wrist sensor read through a driver-like wrapper."""

    def __init__(self, inner: Plant):
        self.inner, self.n, self.joint_names = inner, inner.n, inner.joint_names
        self.n_env_states = inner.n_env_states
        self.calls = {"reset": 0, "sense": 0, "advance": 0}

    def reset(self, q0, dq0):
        self.calls["reset"] += 1
        self.inner.reset(q0, dq0)

    def sense(self) -> Measurement:
        self.calls["sense"] += 1
        return self.inner.sense()

    def advance(self, tau, dt) -> PlantStep:
        self.calls["advance"] += 1
        return self.inner.advance(tau, dt)


def test_a_users_plant_runs_through_the_api():
    from hybrid_impedance.schema import PlantChoice

    raw = _raw(CONFIGS / "paper.yaml")
    raw["simulation"]["duration"] = 0.3
    cc = parse_config(raw, CONFIGS).cases["without_nn"]
    made = []

    def factory(robot, friction, wall, dt):
        made.append(Delayed(make_plant("pinocchio", robot, friction, wall, dt)))
        return made[0]

    mine = cc.model_copy(update={"plant": PlantChoice(engine=factory)})
    a, b = run_case(cc).result, run_case(mine).result
    assert made[0].calls == {"reset": 1, "sense": 301, "advance": 300}
    for name in ("q", "dq", "ddq", "tau", "f_e", "tau_friction", "penetration"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert cc.serialisable and not mine.serialisable  # no YAML form for a callable


class LinkLost(Delayed):
    """A robot-like plant whose link drops at a given sample, raising its own fault."""

    def __init__(self, inner: Plant, where: str, at: int):
        super().__init__(inner)
        self.where, self.at = where, at

    def sense(self) -> Measurement:
        if self.where == "sense" and self.calls["sense"] == self.at:
            raise SimulationFault("connection_lost", self.at * 1e-3, "the link dropped")
        return super().sense()

    def advance(self, tau, dt) -> PlantStep:
        if self.where == "advance" and self.calls["advance"] == self.at:
            raise SimulationFault("robot_reflex", self.at * 1e-3, "a reflex stopped the arm")
        return super().advance(tau, dt)


@pytest.mark.parametrize("where,kind", [("sense", "connection_lost"),
                                        ("advance", "robot_reflex")])
def test_a_plants_own_fault_ends_the_run_and_keeps_the_samples_before_it(where, kind):
    from hybrid_impedance.schema import PlantChoice

    raw = _raw(CONFIGS / "paper.yaml")
    raw["simulation"]["duration"] = 0.3
    cc = parse_config(raw, CONFIGS).cases["without_nn"]

    def factory(robot, friction, wall, dt):
        return LinkLost(make_plant("pinocchio", robot, friction, wall, dt), where, 120)

    full = run_case(cc).result
    r = run_case(cc.model_copy(update={"plant": PlantChoice(engine=factory)})).result
    assert not r.completed and r.fault.kind == kind and r.events[-1].kind == kind
    assert len(r) == 120 and np.array_equal(r.q, full.q[:120])  # the samples before it
    assert np.array_equal(r.tau, full.tau[:120])


# ------------------------------------------------------------ the paper's task


@pytest.fixture(scope="module")
def paper_both():
    raw = _raw(PAPER_MUJOCO)
    ours = copy.deepcopy(raw)
    ours["plant"]["engine"] = "pinocchio"
    return _runs(ours, PAPER_MUJOCO), _runs(raw, PAPER_MUJOCO)


def _contact_events(result):
    return [(e.kind, e.t) for e in result.events if e.kind.startswith("contact")]


@pytest.mark.parametrize("case,tol_q,tol_f", [
    ("without_nn", 1e-3, 0.2),
    # with the network: measured 2.2e-7 rad and 7.5e-4 N (docs/engines.md); the
    # network pulls both runs onto the same reference, 400x/25x margin kept
    ("with_nn", 1e-4, 0.02),
])
def test_both_engines_agree_on_the_papers_task(paper_both, case, tol_q, tol_f):
    a, b = paper_both[0][case].result, paper_both[1][case].result
    assert a.completed and b.completed and len(a) == len(b) == 3000
    assert np.abs(a.q - b.q).max() < tol_q
    assert np.abs(a.f_contact - b.f_contact).max() < tol_f
    assert np.abs(a.f_e - b.f_e).max() < tol_f
    assert _contact_events(a) == _contact_events(b) and _contact_events(a)
    assert np.array_equal(a.f_contact > 0, b.f_contact > 0)


def test_network_cuts_the_papers_errors_100x_on_mujoco(paper_both):
    runs = paper_both[1]
    a, b = runs["without_nn"].metrics, runs["with_nn"].metrics
    for key in ("sse_pos", "sse_vel", "sse_fe"):
        assert a[key] / b[key] >= 100, key


@pytest.mark.parametrize("path", [UR5_WALL, PANDA_WALL], ids=["ur5", "panda"])
def test_six_d_arms_on_mujoco(path):
    raw = _kelvin_voigt(_raw(path))
    raw["plant"] = {"engine": "mujoco"}
    runs = _runs(raw, path)
    for run in runs.values():
        assert run.result.completed and len(run.result) == 3000
        assert (run.result.f_contact > 0).mean() > 0.05
    a, b = runs["without_nn"].metrics, runs["with_nn"].metrics
    assert a["sse_pos"] / b["sse_pos"] >= 10 and a["sse_fe"] / b["sse_fe"] >= 10
    assert (runs["with_nn"].result.f_contact > 0).mean() > 0.9


# ------------------------------------------------------------ surface friction


def test_surface_friction_opposes_sliding_at_mu_times_normal_force():
    # without the network the tool reaches the wall at 1.9 s and slides on it to the end
    cc = parse_config(_raw(CONFIGS / "paper_friction.yaml"), CONFIGS).cases["without_nn"]
    res = run_case(cc).result
    sliding = (res.f_contact > 1.0) & (np.abs(res.dx[:, 1]) > 0.05)   # task x: up the wall
    assert sliding.sum() > 100
    # f_e on task x (along the wall) is the friction the tool exerts on the wall
    ratio = np.abs(res.f_e[sliding, 1]) / res.f_e[sliding, 0]
    assert np.allclose(ratio, 0.3, atol=1e-3)  # measured 0.3 to 1e-15: the elliptic cone saturates
    assert np.all(np.sign(res.f_e[sliding, 1]) == np.sign(res.dx[sliding, 1]))


# ------------------------------------------------------------ bad input


def _bad(tmp_path, capsys, raw, expect):
    bad = tmp_path / "cfg.yaml"
    bad.write_text(yaml.safe_dump(raw))
    out = tmp_path / "out"
    assert main([str(bad), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert expect in err, err
    assert err.startswith("hic-run: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def _paper_mujoco(tmp_path):
    raw = _raw(PAPER_MUJOCO)
    raw["robot"]["urdf"] = str(PUMA)
    return raw


@pytest.mark.parametrize("key,value,expect", [
    ("timestep", 0.0, "plant.mujoco.timestep: "),
    ("timestep", -1e-4, "plant.mujoco.timestep: "),
    ("timestep", 3e-4, "plant.mujoco.timestep: control period 0.001 s is not a whole number "
                       "of MuJoCo steps of 0.0003 s"),
    ("integrator", "leapfrog", "plant.mujoco.integrator"),
])
def test_bad_mujoco_option_is_one_line_exit_2(tmp_path, capsys, key, value, expect):
    raw = _paper_mujoco(tmp_path)
    raw["plant"]["mujoco"][key] = value
    _bad(tmp_path, capsys, raw, expect)


def test_mills_lockhorst_wall_on_mujoco_is_refused(tmp_path, capsys):
    raw = _raw(CONFIGS / "paper.yaml")
    raw["robot"]["urdf"] = str(PUMA)
    raw["plant"] = {"engine": "mujoco"}
    _bad(tmp_path, capsys, raw, "wall.model: MillsLockhorstWall is not a MuJoCo contact")


def test_mujoco_plant_names_its_own_parameter_and_the_builder_the_config_key(puma):
    """The core raises ParameterError on its argument; build_case says the key."""
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.plants.environments import MillsLockhorstWall

    from .conftest import short_case

    wall = MillsLockhorstWall([0.4, 0, 0], [-1, 0, 0], 1e4, 1e4, 100.0)
    with pytest.raises(ParameterError, match="^environment: MillsLockhorstWall is not a "
                       "MuJoCo contact; use wall.model: kelvin_voigt") as exc:
        MujocoPlant(puma, Friction.none(2), wall)
    assert exc.value.key == "environment"
    case = short_case(CONFIGS / "paper.yaml", "with_nn", 0.01, plant={"engine": "mujoco"})
    with pytest.raises(ConfigError, match="^wall.model: MillsLockhorstWall is not a MuJoCo "
                       "contact") as cexc:
        build_case(case)
    assert cexc.value.key == "wall.model"


def test_mesh_mujoco_cannot_decode_is_one_line_exit_2(tmp_path, capsys):
    text = PUMA.read_text()
    (tmp_path / "broken.stl").write_bytes(b"this is not a mesh")
    # a collision mesh on the second link: Pinocchio never opens it, MuJoCo must
    urdf = tmp_path / "puma.urdf"
    i = text.index("<link name=\"link2\">") if "<link name=\"link2\">" in text else None
    assert i is not None, "the puma URDF's link names changed"
    j = text.index(">", i) + 1
    urdf.write_text(text[:j] + '<collision><geometry><mesh filename="broken.stl"/>'
                    '</geometry></collision>' + text[j:])
    raw = _paper_mujoco(tmp_path)
    raw["robot"]["urdf"] = str(urdf)
    _bad(tmp_path, capsys, raw, "plant.engine: MuJoCo cannot compile puma.urdf")
    # the plant itself names its argument
    with pytest.raises(ParameterError, match="^robot: MuJoCo cannot compile puma.urdf") as exc:
        MujocoPlant(load_urdf(urdf, "tool"), Friction.none(2), FreeSpace())
    assert exc.value.key == "robot"


def test_resolved_config_records_the_engine(tmp_path):
    raw = _paper_mujoco(tmp_path)
    raw["simulation"]["duration"] = 0.05
    cfgp = tmp_path / "c.yaml"
    cfgp.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    assert main([str(cfgp), "--out", str(out), "--no-figures", "--case", "without_nn"]) == 0
    resolved = yaml.safe_load((out / "config.resolved.yaml").read_text())
    assert resolved["plant"]["engine"] == "mujoco"
    assert resolved["wall"]["model"] == "kelvin_voigt"
    assert json.loads((out / "metrics.json").read_text())["cases"]["without_nn"]["completed"]
    # the same config on our plant: the same CSV columns
    raw["plant"]["engine"] = "pinocchio"
    cfgp.write_text(yaml.safe_dump(raw))
    assert main([str(cfgp), "--out", str(tmp_path / "ours"), "--no-figures", "--case",
                 "without_nn"]) == 0
    header = (out / "without_nn.csv").read_text().split("\n", 1)[0]
    assert header == (tmp_path / "ours" / "without_nn.csv").read_text().split("\n", 1)[0]


def test_options_refuse_bad_values_in_the_api():
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.schema import PlantChoice

    from .conftest import short_case

    # the core names its own parameter; the schema and the builder the config key
    with pytest.raises(ParameterError, match="^timestep: must be > 0 s") as exc:
        MujocoOptions(timestep=0.0)
    assert exc.value.key == "timestep"
    with pytest.raises(ConfigError, match="plant.mujoco.timestep"):
        PlantChoice(engine="mujoco", mujoco={"timestep": 0.0})
    with pytest.raises(ParameterError, match="^timestep: control period 0.001 s is not a "
                       "whole number of MuJoCo steps") as exc:
        MujocoOptions(timestep=3e-4).steps_per_period(1e-3)
    assert exc.value.key == "timestep"
    case = short_case(PAPER_MUJOCO, "with_nn", 0.01, plant={"mujoco": {"timestep": 3e-4}})
    with pytest.raises(ConfigError, match="plant.mujoco.timestep"):
        build_case(case)
    assert MujocoOptions(timestep=2.5e-4).steps_per_period(1e-3) == 4


def test_a_mujoco_experiment_round_trips_through_its_config():
    """A run folder's config.resolved.yaml gives back the same engine, options and wall."""
    from hybrid_impedance.schema.config import dump_resolved

    path = CONFIGS / "paper_friction.yaml"
    cfg = parse_config(_raw(path), CONFIGS)
    again = parse_config(yaml.safe_load(dump_resolved(cfg)), CONFIGS)
    cc, cc2 = cfg.cases["without_nn"], again.cases["without_nn"]
    assert cc2.plant.engine == "mujoco" and cc2.plant.mujoco == cc.plant.mujoco
    w, w2 = cc.wall.build(), cc2.wall.build()
    assert isinstance(w2, KelvinVoigtWall)
    for name in ("K", "B", "offset", "friction"):
        assert getattr(w2, name) == getattr(w, name)


class Recording(Delayed):
    """A real-time-like plant that keeps its own per-cycle record and timing summary."""

    def __init__(self, inner: Plant):
        super().__init__(inner)
        self.t: list[float] = []

    def reset(self, q0, dq0):
        self.t = []
        super().reset(q0, dq0)

    def sense(self) -> Measurement:
        self.t.append(len(self.t) * 1e-3)
        return super().sense()

    def record(self) -> dict:
        return {"t": np.array(self.t), "compute": np.full(len(self.t), 1e-4)}

    def timing(self) -> dict:
        return {"samples": float(len(self.t)), "compute_p50_ms": 0.1, "unknown": float("nan")}


def test_a_plants_own_record_goes_into_the_run_folder_and_metrics(tmp_path):
    from hybrid_impedance.experiment.run import run_case, write_run_folder
    from hybrid_impedance.schema import PlantChoice

    raw = _raw(CONFIGS / "paper.yaml")
    raw["simulation"]["duration"] = 0.2
    cc = parse_config(raw, CONFIGS).cases["without_nn"]

    def factory(robot, friction, wall, dt):
        return Recording(make_plant("pinocchio", robot, friction, wall, dt))

    run = run_case(cc.model_copy(update={"plant": PlantChoice(engine=factory)}))
    assert run.metrics["plant_timing"] == {"samples": 201.0, "compute_p50_ms": 0.1,
                                           "unknown": None}  # NaN saved as null
    out = write_run_folder(tmp_path / "run", {"without_nn": run}, name="rec", figures=False)
    with np.load(out / "without_nn_plant.npz") as f:
        assert len(f["t"]) == 201 and np.allclose(f["compute"], 1e-4)
    assert "plant_timing" in json.loads((out / "metrics.json").read_text())["cases"][
        "without_nn"]
    plain = write_run_folder(tmp_path / "plain", {"without_nn": run_case(cc)}, name="p",
                             figures=False)
    assert not (plain / "without_nn_plant.npz").exists()  # our plant keeps no record
