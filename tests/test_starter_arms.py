"""hic-init on arms a new user brings: no tool known yet, a joint named like a link, planar.

The URDFs are generated here: small arms of uniform rods, each property of
the issue built in on purpose.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main as hic_run
from hybrid_impedance.cli.init import main as hic_init


def _rod(name: str, mass: float, length: float, axis: str) -> str:
    """A link: a uniform rod of ``length`` along its local ``axis`` (x or z)."""
    c = {"x": f"{length / 2} 0 0", "z": f"0 0 {length / 2}"}[axis]
    i_long, i_cross = 1e-4 * mass, mass * length ** 2 / 12 + 1e-4 * mass
    ixx, iyy, izz = (i_long, i_cross, i_cross) if axis == "x" else (i_cross, i_cross, i_long)
    return (f'<link name="{name}"><inertial><origin xyz="{c}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>'
            "</inertial></link>")


def _joint(name: str, parent: str, child: str, xyz: str, axis: str = "0 -1 0",
           kind: str = "revolute", effort: float = 60.0) -> str:
    limit = "" if kind == "fixed" else \
        f'<axis xyz="{axis}"/><limit lower="-2.8" upper="2.8" effort="{effort}" velocity="3"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}"/>{limit}</joint>')


def planar_urdf(n: int, length: float = 0.3, axis: str = "0 -1 0") -> str:
    """An n-joint planar arm, links along x, joints about ``axis`` (-y: in the world x-z
    plane), tool at the tip."""
    parts = ['<robot name="planar">', '<link name="base_link"/>']
    parent = "base_link"
    for i in range(1, n + 1):
        parts += [_rod(f"link{i}", 2.0 / i, length, "x"),
                  _joint(f"joint{i}", parent, f"link{i}", f"{length if i > 1 else 0} 0 0",
                         axis, effort=60.0 / i)]
        parent = f"link{i}"
    parts += ['<link name="tool"/>', _joint("tool_joint", parent, "tool", f"{length} 0 0",
                                            kind="fixed"), "</robot>"]
    return "\n".join(parts)


def clash_urdf(link_name: str = "gripper") -> str:
    """A 4-joint arm (yaw, three pitches) and a gripper joint; the gripper's link is
    ``link_name`` (``gripper``: the joint's own name, as on SO-ARM100)."""
    return "\n".join([
        '<robot name="clash">', '<link name="base"/>',
        _rod("l1", 1.0, 0.1, "z"), _rod("l2", 1.0, 0.3, "z"), _rod("l3", 0.8, 0.3, "z"),
        _rod("l4", 0.3, 0.1, "z"), _rod(link_name, 0.1, 0.05, "z"), '<link name="tip"/>',
        _joint("j1", "base", "l1", "0 0 0.05", "0 0 1"),
        _joint("j2", "l1", "l2", "0 0 0.1", "0 1 0"),
        _joint("j3", "l2", "l3", "0 0 0.3", "0 1 0"),
        _joint("j4", "l3", "l4", "0 0 0.3", "0 1 0", effort=20.0),
        _joint("gripper", "l4", link_name, "0 0 0.1", "0 0 1", effort=5.0),
        _joint("tip_joint", link_name, "tip", "0 0 0.05", kind="fixed"), "</robot>"])


@pytest.fixture()
def write(tmp_path):
    def _write(name: str, text: str):
        path = tmp_path / name
        path.write_text(text)
        return path
    return _write


# --- a joint named like a link ----------------------------------------------------------------

def test_locking_a_joint_named_like_a_link_gives_the_same_arm(write):
    from hybrid_impedance.robot import load_urdf

    same = load_urdf(write("same.urdf", clash_urdf()), "tip", locked_joints=["gripper"])
    other = load_urdf(write("other.urdf", clash_urdf("gripper_link")), "tip",
                      locked_joints=["gripper"])
    assert same.joint_names == other.joint_names == ["j1", "j2", "j3", "j4"]
    q = same.configuration(np.array([0.3, -0.4, 0.9, 0.2]))
    assert np.allclose(same.tool_pose(q).homogeneous, other.tool_pose(q).homogeneous)
    assert np.allclose(same.mass_matrix(q), other.mass_matrix(q))
    # the link keeps its name, and as a tool frame it is the link's (not the locked joint's)
    link = load_urdf(write("same2.urdf", clash_urdf()), "gripper", locked_joints=["gripper"])
    ref = load_urdf(write("other2.urdf", clash_urdf("gripper_link")), "gripper_link",
                    locked_joints=["gripper"])
    assert np.allclose(link.tool_pose(q).homogeneous, ref.tool_pose(q).homogeneous)


def _init_and_run(tmp_path, urdf, tool: str, surface: str = "wall", lock=()) -> dict:
    """hic-init a 1 s starter, check it, hic-run it; the cases' metrics."""
    out = tmp_path / f"{surface}.yaml"
    argv = [str(urdf), "--tool", tool, "--surface", surface, "--out", str(out),
            "--duration", "1"]
    if lock:
        argv += ["--lock", *lock]
    assert hic_init(argv) == 0
    cfg = yaml.safe_load(out.read_text())
    assert cfg["robot"].get("locked_joints", []) == list(lock)
    run = tmp_path / f"run_{surface}"
    assert hic_run([str(out), "--out", str(run), "--no-figures"]) == 0
    cases = json.loads((run / "metrics.json").read_text())["cases"]
    assert cases["without_nn"]["completed"] and cases["with_nn"]["completed"]
    return {"config": cfg, **cases}


def test_hic_init_then_hic_run_with_a_joint_named_like_a_link_locked(write, tmp_path, capsys):
    urdf = write("clash.urdf", clash_urdf())
    assert hic_init([str(urdf), "--tool", "tip", "--lock", "gripper", "--describe"]) == 0
    assert "4 moving joints" in capsys.readouterr().out
    m = _init_and_run(tmp_path, urdf, "tip", lock=["gripper"])
    assert m["with_nn"]["sse_fe"] < m["without_nn"]["sse_fe"]


# --- --describe without --tool -------------------------------------------------------------

def test_describe_without_a_tool_lists_the_leaf_links_first(write, capsys):
    urdf = write("clash.urdf", clash_urdf())
    assert hic_init([str(urdf), "--describe"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "arm clash.urdf: 5 moving joints, 3.2 kg moving mass"
    listed = [line.split(":")[0].strip() for line in out if " link, parent joint " in line]
    assert listed == ["tip", "gripper", "l4", "l3", "l2", "l1"]   # the base is no candidate
    assert "  tip: leaf link, parent joint 'tip_joint' (fixed, moved by 'gripper'), 0.9 m " \
           "from the base" in out
    assert "  gripper: inner link, parent joint 'gripper' (revolute), 0.85 m from the base" in out
    # with the gripper locked its link and the tip are moved by j4
    assert hic_init([str(urdf), "--describe", "--lock", "gripper"]) == 0
    out = capsys.readouterr().out
    assert "4 moving joints" in out and "parent joint 'gripper' (locked, moved by 'j4')" in out


def test_describe_without_a_tool_on_the_ur5_puts_its_flange_frames_first(capsys):
    from hybrid_impedance.experiment.starter import tool_candidates

    frames = tool_candidates("ur_description/urdf/ur5_robot.urdf")
    leaves = [c.name for c in frames.candidates if c.leaf]
    assert sorted(leaves) == ["ee_link", "tool0"]
    assert [c.leaf for c in frames.candidates] == [True] * 2 + [False] * 6
    assert "shoulder_link" in [c.name for c in frames.candidates]
    assert "base_link" not in [c.name for c in frames.candidates]   # moved by no joint


def test_hic_init_without_a_tool_is_a_one_line_error(write, capsys):
    urdf = write("clash.urdf", clash_urdf())
    assert hic_init([str(urdf), "--surface", "wall", "--out", str(urdf) + ".yaml"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "hic-init: error: --tool: the tool frame is needed to write a config; " \
                  "'hic-init URDF --describe' lists the frames that could be the tool"
    assert hic_init([str(urdf), "--describe", "--lock", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nope" in err and "j1" in err


def test_hic_init_then_hic_run_on_the_so_arm100_with_its_gripper_locked(tmp_path):
    # example-robot-data's SO-ARM100: joint 'gripper' moves the jaw, link 'gripper' is the hand
    m = _init_and_run(tmp_path, "so_arm_description/urdf/so100.urdf", "gripper",
                      lock=["gripper"])
    assert m["config"]["robot"]["tool_frame"] == "gripper"
    assert m["with_nn"]["sse_fe"] < m["without_nn"]["sse_fe"]


def test_a_urdf_given_relative_to_here_is_written_as_an_absolute_path(write, monkeypatch):
    from hybrid_impedance.experiment.starter import starter_config

    urdf = write("clash.urdf", clash_urdf())
    monkeypatch.chdir(urdf.parent)   # hic-run resolves a relative path against the config's folder
    sc = starter_config("clash.urdf", "tip", "wall", lock=["gripper"], candidates=500)
    assert sc.config["robot"]["urdf"] == str(urdf.resolve())


def test_describe_gives_a_prismatic_joints_limits_in_metres_and_newtons(write, capsys):
    urdf = write("slider.urdf", clash_urdf().replace('name="gripper" type="revolute"',
                                                     'name="gripper" type="prismatic"'))
    assert hic_init([str(urdf), "--describe"]) == 0
    out = capsys.readouterr().out
    assert "  gripper: [-2.8, 2.8] m, effort 5 N, velocity 3 m/s" in out
    assert "  j4: [-2.8, 2.8] rad, effort 20 N·m, velocity 3 rad/s" in out

# --- planar arms -------------------------------------------------------------------------

def _assert_planar_task(cfg: dict, plane_normal) -> None:
    task, wall = cfg["task"], cfg["wall"]
    assert task["force_axes"] == ["z"] and task["impedance_axes"] == ["x"]
    assert len(task["Md"]) == len(task["Kd"]) == 2
    n = np.asarray(plane_normal, float)
    assert abs(np.dot(wall["normal"], n)) < 1e-9          # the force axis is in the plane
    assert abs(np.dot(wall["tangent"], n)) < 1e-9         # and so is the slide (task x)
    p0, p1 = np.array(task["start"]["position"]), np.array(task["motion"]["end"]["position"])
    assert abs(np.dot(p1 - p0, n)) < 1e-9 and np.linalg.norm(p1 - p0) > 0.05


def test_the_papers_two_link_arm_gets_a_planar_task_that_runs(tmp_path, monkeypatch):
    from .conftest import ROOT

    monkeypatch.chdir(ROOT)   # the URDF given relative to here, the config written elsewhere
    m = _init_and_run(tmp_path, "urdf/puma560_2dof.urdf", "tool")
    cfg = m["config"]
    assert cfg["robot"]["urdf"] == str(ROOT / "urdf" / "puma560_2dof.urdf")
    _assert_planar_task(cfg, [0, 1, 0])
    assert "nullspace" not in cfg["task"]                 # two joints, two task axes
    assert m["with_nn"]["sse_fe"] < m["without_nn"]["sse_fe"]


@pytest.mark.parametrize("surface", ["wall", "table"])
def test_a_three_joint_planar_arm_gets_a_planar_task_that_runs(surface, write, tmp_path,
                                                               capsys):
    urdf = write("planar3.urdf", planar_urdf(3))
    assert hic_init([str(urdf), "--tool", "tool", "--describe"]) == 0
    assert "planar: the tool moves in the plane through the shoulder with normal " \
           "[0.0, 1.0, 0.0]" in capsys.readouterr().out
    m = _init_and_run(tmp_path, urdf, "tool", surface)
    _assert_planar_task(m["config"], [0, 1, 0])
    assert m["config"]["task"]["nullspace"] == {"stiffness": 50.0, "damping": 10.0}
    a, b = m["without_nn"], m["with_nn"]
    assert b["sse_fe"] < a["sse_fe"] and b["sse_pos"] < a["sse_pos"]
    assert b["max_nullspace_posture_error"] < 0.1        # rad: the self-motion held


def test_a_horizontal_planar_arm_presses_on_a_wall_and_refuses_a_table(write, tmp_path,
                                                                       capsys):
    urdf = write("flat.urdf", planar_urdf(2, axis="0 0 1"))
    out = tmp_path / "table.yaml"
    assert hic_init([str(urdf), "--tool", "tool", "--surface", "table", "--out",
                     str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("hic-init: error: --surface: the tool of flat.urdf moves in the plane with "
                   "normal [0.0, 0.0, 1.0], and a table (outward normal [0.0, 0.0, 1.0]) is "
                   "not at right angles to that plane: the tool could not press on it; try "
                   "--surface wall")
    assert not out.exists()
    m = _init_and_run(tmp_path, urdf, "tool", "wall")
    _assert_planar_task(m["config"], [0, 0, 1])
    assert m["with_nn"]["sse_fe"] < m["without_nn"]["sse_fe"]
