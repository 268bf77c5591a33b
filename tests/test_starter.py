"""hic-init: inspect an arm, write a starter config, and hic-run it at 1 ms.

The end-to-end runs are shortened to 1 s (the starter's 3 s default takes
about three times as long); contact must hold over the last 0.5 s of them.
"""

import csv
import json

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main as hic_run
from hybrid_impedance.cli.init import main as hic_init
from hybrid_impedance.experiment.starter import starter_config

from .conftest import PAPER

ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", []),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp",
              ["panda_finger_joint1", "panda_finger_joint2"]),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", []),
    "z1": ("z1_description/urdf/z1.urdf", "gripperStator", ["jointGripper"]),
}


def test_describe_prints_the_inspection(capsys):
    assert hic_init(["kinova_description/robots/kinova.urdf", "--tool",
                     "j2s6s200_end_effector", "--describe"]) == 0
    out = capsys.readouterr().out
    assert "6 moving joints" in out and "j2s6s200_joint_1: continuous" in out
    assert "approach axis (out of the gripper): tool +x" in out
    assert "reach:" in out


def test_approach_axes_of_the_example_arms():
    from hybrid_impedance.experiment.starter import inspect_arm

    got = {k: inspect_arm(p, t, lock=lk, samples=10)[1].approach for k, (p, t, lk) in
           ARMS.items()}
    assert got == {"ur5": "+z", "panda": "+z", "kinova": "+x", "z1": "+x"}


@pytest.mark.parametrize("arm", list(ARMS))
def test_hic_init_then_hic_run_at_1_ms(arm, tmp_path, capsys):
    urdf, tool, lock = ARMS[arm]
    out = tmp_path / f"{arm}.yaml"
    argv = [urdf, "--tool", tool, "--surface", "wall", "--out", str(out), "--duration", "1"]
    if lock:
        argv += ["--lock", *lock]
    assert hic_init(argv) == 0
    printed = capsys.readouterr().out
    assert "tool +" in printed and "imex" in printed
    cfg = yaml.safe_load(out.read_text())
    assert cfg["simulation"]["control_period"] == 0.001
    assert cfg["simulation"].get("integration_step") is None      # one step per 1 ms
    assert cfg["simulation"]["duration"] == 1.0                    # shortened (module doc)
    run = tmp_path / "run"
    assert hic_run([str(out), "--out", str(run), "--no-figures"]) == 0
    m = json.loads((run / "metrics.json").read_text())["cases"]
    a, b = m["without_nn"], m["with_nn"]
    assert a["completed"] and b["completed"]
    assert a["sse_pos"] / b["sse_pos"] >= 10 and a["sse_fe"] / b["sse_fe"] >= 10
    with open(run / "with_nn.csv") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    f_contact = np.array([float(r["f_e"]) for r in rows])
    assert np.all(f_contact[t >= 0.5] > 0), "the tool left the surface after 0.5 s"


def test_starter_start_pose_is_on_the_surface_with_the_tool_axis_into_it():
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.schema.config import parse_config

    sc = starter_config(*ARMS["z1"][:2], "table", lock=ARMS["z1"][2], candidates=1500)
    scen = build_case(parse_config(sc.config, ".", name="z1").base)
    T = scen.robot.tool_pose(scen.q0)
    assert abs(scen.environment.penetration(T.translation)) < 1e-6                # m
    assert T.rotation[:, 0] @ np.array([0, 0, -1.0]) > 1 - 1e-6            # tool x down
    assert 0 < sc.config["task"]["singularity"]["sigma_threshold"] <= 0.5 * sc.sigma_min


def test_a_surface_facing_away_from_the_arm_warns(tmp_path, capsys):
    raw = yaml.safe_load(PAPER.read_text())
    raw["robot"]["urdf"] = str((PAPER.parent / raw["robot"]["urdf"]).resolve())
    raw["wall"]["normal"] = [1.0, 0.0, 0.0]   # flipped: the arm would pull towards its base
    raw["simulation"]["duration"] = 0.05
    raw["cases"] = {"without_nn": {}}
    raw.pop("compare")
    path = tmp_path / "flipped.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert hic_run([str(path), "--out", str(tmp_path / "run"), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "hic-run: warning: case without_nn: wall.normal [1.0, 0.0, 0.0] points away " \
           "from the arm: its shoulder at" in err and "mm behind the surface" in err
    events = json.loads((tmp_path / "run" / "without_nn_events.json").read_text())
    events = events if isinstance(events, list) else events["events"]
    assert events[0]["kind"] == "surface_faces_away" and events[0]["t"] == 0.0
