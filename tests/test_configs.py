"""Each shipped 6-D config end to end through hic-run: the network's ≥ 10× improvement."""

import json

import pytest

from hybrid_impedance.cli import main

from .conftest import PANDA_WALL, UR5_WALL


def _run(path, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / path.stem
    assert main([str(path), "--out", str(out), "--no-figures"]) == 0
    return json.loads((out / "metrics.json").read_text())["cases"], out


@pytest.fixture(scope="module")
def ur5_run(tmp_path_factory):
    return _run(UR5_WALL, tmp_path_factory)


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    return _run(PANDA_WALL, tmp_path_factory)


@pytest.mark.parametrize("which", ["ur5_run", "panda_run"])
def test_network_cuts_force_and_position_errors_tenfold(which, request):
    m, out = request.getfixturevalue(which)
    a, b = m["without_nn"], m["with_nn"]
    for key in ("sse_pos", "sse_vel", "sse_fe", "sse_rot"):
        assert a[key] / b[key] >= 10, key
    for case in (a, b):
        assert case["completed"] and case["samples"] == 3000
        assert case["damped_samples"] == 0 and case["torque_saturated_samples"] == 0
    # the model error is felt: without the network the force error is newtons
    assert a["max_abs_fe_error"] > 1.0 and b["max_abs_fe_error"] < 0.25
    files = {p.name for p in out.iterdir()}
    assert {"metrics.json", "without_nn.csv", "with_nn.csv", "config.resolved.yaml",
            "with_nn_weights_initial.npz"} <= files


def test_panda_nullspace_posture_error_stays_bounded(panda_run):
    m, _ = panda_run
    for case in m.values():
        assert case["max_nullspace_posture_error"] < 0.1          # rad
        assert case["final_nullspace_posture_error"] <= case["max_nullspace_posture_error"]


def test_six_d_csv_has_rotational_columns(ur5_run):
    _, out = ur5_run
    header = (out / "with_nn.csv").read_text().split("\n", 1)[0].split(",")
    for axis in ("z", "x", "y", "rx", "ry", "rz"):
        for col in ("x", "x_ref", "e", "eps", "phi", "f_e"):
            assert f"{col}_{axis}" in header
    assert sum(h.startswith("q_") for h in header) == 6


@pytest.mark.parametrize("path,mutate,expect", [
    (UR5_WALL, lambda c: c["task"]["start"].update(position=[1.5, 0.1, 0.45]),
     "cannot reach the pose p = [1.5, 0.1, 0.45] m on axes ['z', 'x', 'y', 'rx', 'ry', 'rz']"),
    (PANDA_WALL, lambda c: c["robot"]["friction"].update(smoothing_velocity=0.01),
     "simulation.integration_step: 0.001 s is too long for explicit rk4"),
    (PANDA_WALL, lambda c: c["task"].update(seed_posture=[0.0] * 9),
     "task.seed_posture: needs 7 joint values, got 9"),
    (PANDA_WALL, lambda c: c["robot"].update(locked_joints=["panda_finger_joint3"]),
     "unknown joint 'panda_finger_joint3' (did you mean 'panda_finger_joint2'?)"),
])
def test_six_d_config_errors_one_line(tmp_path, capsys, path, mutate, expect):
    import yaml

    cfg = yaml.safe_load(path.read_text())
    mutate(cfg)
    bad = tmp_path / "cfg.yaml"
    bad.write_text(yaml.safe_dump(cfg))
    assert main([str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert expect in err and err.count("\n") == 1 and "Traceback" not in err
