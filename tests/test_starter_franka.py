"""hic-init for the arms of issue 27: a 5-joint arm on a table, the FR3 for libfranka.

The end-to-end runs are 1 s (as tests/test_starter_arms.py): hic-init writes a
config, hic-run runs both of its cases to the end.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main as hic_run
from hybrid_impedance.cli.init import main as hic_init

SO100 = ("so_arm_description/urdf/so100.urdf", "gripper", ["gripper"])


def _init(tmp_path, urdf, tool, surface, lock=(), extra=()) -> tuple[dict, str]:
    out = tmp_path / f"{surface}.yaml"
    argv = [str(urdf), "--tool", tool, "--surface", surface, "--out", str(out),
            "--duration", "1", *extra]
    if lock:
        argv += ["--lock", *lock]
    assert hic_init(argv) == 0
    return yaml.safe_load(out.read_text()), str(out)


def _run(tmp_path, path: str, surface: str) -> dict:
    run = tmp_path / f"run_{surface}"
    assert hic_run([path, "--out", str(run), "--no-figures"]) == 0
    return json.loads((run / "metrics.json").read_text())["cases"]


@pytest.mark.parametrize("surface", ["wall", "table"])
def test_the_so_arm100_gets_a_five_axis_task_that_runs_first_try(surface, tmp_path, capsys):
    """Five joints: z by force, x y and the two rotations it has at the start by impedance."""
    urdf, tool, lock = SO100
    cfg, path = _init(tmp_path, urdf, tool, surface, lock)
    notes = capsys.readouterr().out
    task = cfg["task"]
    assert task["force_axes"] == ["z"]
    ia = task["impedance_axes"]
    assert ia[:2] == ["x", "y"] and len(ia) == 4 and set(ia[2:]) < {"rx", "ry", "rz"}
    assert len(task["Md"]) == len(task["Kd"]) == 5
    if surface == "table":
        # the best conditioned posture (within 25° of the table's normal) prefers rx, ry;
        # pointing straight down the arm cannot turn about both horizontal axes
        assert "cannot hold ['rx', 'ry']" in notes
    cases = _run(tmp_path, path, surface)
    a, b = cases["without_nn"], cases["with_nn"]
    assert a["completed"] and b["completed"]
    assert b["sse_fe"] < a["sse_fe"]
    # the start is on the surface and the slide along it
    p0 = np.array(task["start"]["position"])
    p1 = np.array(task["motion"]["end"]["position"])
    n = np.array(cfg["wall"]["normal"])
    assert abs(float((p0 - np.array(cfg["wall"]["point"])) @ n)) < 1e-9
    assert abs(float((p1 - p0) @ n)) < 1e-9 and np.linalg.norm(p1 - p0) > 0.01


def five_joint_urdf() -> str:
    """A yaw, three pitches and a roll about the tool axis (the SO-ARM's kinematics, rods)."""
    from .test_starter_arms import _joint, _rod

    return "\n".join([
        '<robot name="arm5">', '<link name="base"/>',
        _rod("l1", 1.0, 0.1, "z"), _rod("l2", 1.0, 0.3, "z"), _rod("l3", 0.8, 0.3, "z"),
        _rod("l4", 0.3, 0.1, "z"), _rod("l5", 0.1, 0.05, "z"), '<link name="tip"/>',
        _joint("j1", "base", "l1", "0 0 0.05", "0 0 1"),
        _joint("j2", "l1", "l2", "0 0 0.1", "0 1 0"),
        _joint("j3", "l2", "l3", "0 0 0.3", "0 1 0"),
        _joint("j4", "l3", "l4", "0 0 0.3", "0 1 0", effort=20.0),
        _joint("j5", "l4", "l5", "0 0 0.1", "0 0 1", effort=5.0),
        _joint("tip_joint", "l5", "tip", "0 0 0.05", kind="fixed"), "</robot>"])


@pytest.mark.parametrize("surface", ["wall", "table"])
def test_any_five_joint_arm_gets_a_five_axis_task_that_runs(surface, tmp_path):
    urdf = tmp_path / "arm5.urdf"
    urdf.write_text(five_joint_urdf())
    cfg, path = _init(tmp_path, urdf, "tip", surface)
    ia = cfg["task"]["impedance_axes"]
    assert cfg["task"]["force_axes"] == ["z"] and ia[:2] == ["x", "y"] and len(ia) == 4
    cases = _run(tmp_path, path, surface)
    assert cases["without_nn"]["completed"] and cases["with_nn"]["completed"]
    assert cases["with_nn"]["sse_fe"] < cases["without_nn"]["sse_fe"]


# --- the FR3 through libfranka (--plant franka) -------------------------------------------

FR3 = ("franky-sim://fr3.urdf", "fr3_hand_tcp", ["fr3_finger_joint1", "fr3_finger_joint2"])


def _require(*mods: str) -> None:
    """Fail, never skip, without the Franka stack."""
    missing = []
    for mod in mods:
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing:
        pytest.fail(f"{', '.join(missing)} not installed: pip install 'hybrid-impedance[franka]'")


def test_the_home_posture_is_the_installed_franky_sims():
    _require("franky_sim")
    from franky_sim.constants import DEFAULT_INITIAL_JOINT_POS

    from hybrid_impedance.experiment.starter.config import FRANKY_SIM_HOME

    assert tuple(DEFAULT_INITIAL_JOINT_POS) == FRANKY_SIM_HOME


def _fr3_table(tmp_path, capsys, duration: str = "1"):
    _require("franky_sim", "pylibfranka")
    urdf, tool, lock = FR3
    out = tmp_path / "fr3.yaml"
    assert hic_init([urdf, "--tool", tool, "--surface", "table", "--lock", *lock,
                     "--plant", "franka", "--out", str(out), "--duration", duration]) == 0
    return yaml.safe_load(out.read_text()), out, capsys.readouterr().out


def test_hic_init_writes_the_fr3s_franka_config_around_its_home(tmp_path, capsys):
    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.experiment.starter.config import (
        FR3_PAD_BEYOND_TCP,
        FRANKA_PLANT,
        FRANKY_SIM_HOME,
    )
    from hybrid_impedance.plants.franka_options import FrankaOptions

    cfg, path, notes = _fr3_table(tmp_path, capsys)
    assert cfg["plant"] == FRANKA_PLANT
    assert cfg["robot"]["urdf"] == "franky-sim://fr3.urdf"   # resolved when loaded
    assert set(cfg["cases"]) == {"without_nn", "with_nn", "momentum_observer"}
    for name in cfg["cases"]:                                 # every case validates
        case, options = load_case(path, name)
        assert isinstance(options, FrankaOptions) and options.wrench == "observer"
        assert options.observer_gain == 200.0 and options.host == "127.0.0.1"
    case = load_case(path, "without_nn")[0]
    task = cfg["task"]
    assert task["force_axes"] == ["z"] and len(task["impedance_axes"]) == 5
    # the slide is centred on the tool at the home posture, on the table, the hand down
    robot = load_robot(case.robot)
    home = robot.tool_pose(robot.configuration(np.array(FRANKY_SIM_HOME)))
    p0 = np.array(task["start"]["position"])
    p1 = np.array(task["motion"]["end"]["position"])
    assert np.allclose(0.5 * (p0 + p1), home.translation, atol=2e-6)
    assert np.allclose(cfg["wall"]["point"], p0) and cfg["wall"]["normal"] == [0.0, 0.0, 1.0]
    assert np.linalg.norm(p1 - p0) > 0.1
    # the start posture is near the home, which the plant's approach move starts from
    assert np.abs(np.array(task["seed_posture"]) - FRANKY_SIM_HOME).max() < 0.2
    assert "the plant's approach move from home is short" in notes
    # and the simulator's table goes where the finger pads touch at the config's table
    point = p0 - FR3_PAD_BEYOND_TCP * np.array([0.0, 0.0, 1.0])
    assert ("--point " + " ".join(f"{v:.4g}" for v in point) + " --normal 0 0 1") in notes


def test_hic_init_refuses_the_franka_plant_for_an_arm_that_is_not_an_fr3(tmp_path, capsys):
    urdf, tool, lock = SO100
    out = tmp_path / "x.yaml"
    assert hic_init([urdf, "--tool", tool, "--surface", "table", "--lock", *lock,
                     "--plant", "franka", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("hic-init: error: --plant: the franka plant drives a Franka FR3 (7 joints); "
                   "so100.urdf has 5 moving joints")
    assert not out.exists()


def test_the_fr3s_generated_config_presses_franky_sims_table(tmp_path, capsys):
    """The config hic-init wrote, on the simulator started as its notes say.

    Its observer-based case (1 s): without a compensator the controller's 20 %
    model error holds the tool off the table for most of a 1 s run (as on
    configs/fr3_wall.yaml, whose uncompensated SSE(f_e) is 300 times the
    compensated ones'), which would say nothing about where the table is.
    """
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from hybrid_impedance.experiment.franka import load_case, run_case
    from hybrid_impedance.plants.franka_sim import true_force

    cfg, path, notes = _fr3_table(tmp_path, capsys)
    cmd = next(line for line in notes.splitlines() if "franka_sim --point" in line)
    args = cmd.split("franka_sim ", 1)[1].split(" (")[0].split()
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    log = tmp_path / "contact.npz"
    proc = subprocess.Popen([sys.executable, "-m", "hybrid_impedance.cli.franka_sim", *args,
                             "--log", str(log)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=root)
    try:
        deadline, line = time.monotonic() + 90, ""
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if line.startswith("ready") or proc.poll() is not None:
                break
        assert line.startswith("ready"), proc.stderr.read()[-2000:]
        # franky-sim takes the first free loopback address (another simulator may hold
        # 127.0.0.1): connect to the one it printed
        case, options = load_case(path, "momentum_observer", {"host": line.split()[1]})
        run, plant = run_case(case, options)
        rec = plant.record()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
    assert run.result.completed, run.result.fault
    assert plant.move_time <= 1.5          # s: the approach from home is short
    f_true = true_force(rec, dict(np.load(log)))
    # the table is touched early (measured: from 0.21 s on) and pressed at the profile's
    # end value (10 N at 1 s; measured 9.99 N over the last 0.1 s)
    assert (f_true > 0).mean() > 0.7
    assert abs(np.nanmean(f_true[-100:]) - cfg["task"]["force"]["end"]) < 1.0
