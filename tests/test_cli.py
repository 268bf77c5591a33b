"""End to end: hic-run on the paper config, and config errors."""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main

from .conftest import PAPER


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "paper"
    code = main([str(PAPER), "--out", str(out)])
    assert code == 0
    return out


def test_paper_reproduction_ratios(paper_run):
    m = json.loads((paper_run / "metrics.json").read_text())["cases"]
    a, b = m["without_nn"], m["with_nn"]
    assert a["sse_pos"] / b["sse_pos"] >= 1000
    assert a["sse_vel"] / b["sse_vel"] >= 100
    assert a["sse_fe"] / b["sse_fe"] >= 100
    # ε falls close to zero within a few tenths of a second (paper: ~0.2 s) ...
    assert b["eps_settle_time"] is not None and b["eps_settle_time"] < 0.3
    # ... and without the network it does not.
    assert a["eps_settle_time"] is None
    # the uncompensated errors are of the paper's order (Table 1: 1.184, 2.115, 1.44e4)
    assert 0.3 < a["sse_pos"] < 5 and 0.3 < a["sse_vel"] < 10 and 3e3 < a["sse_fe"] < 1e5


def test_run_folder_contents(paper_run):
    files = {p.name for p in paper_run.iterdir()}
    assert {"metrics.json", "without_nn.csv", "with_nn.csv", "config.resolved.yaml",
            "figures", "with_nn_weights_initial.npz"} <= files
    assert not (paper_run.parent / "paper.partial").exists()
    figs = {p.name for p in (paper_run / "figures").iterdir()}
    for case in ("without_nn", "with_nn"):
        for kind in ("positions", "eps_phi", "force_torque", "errors"):
            assert f"{case}_{kind}.png" in figs
    assert {"compare_cases.png", "compare_errors_log.png", "sse_summary.png"} <= figs
    meta = json.loads((paper_run / "metrics.json").read_text())
    assert len(meta["config_sha256"]) == 64 and "pinocchio" in meta["versions"]


def test_csv_log_columns_and_sse(paper_run):
    with open(paper_run / "with_nn.csv") as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(paper_run / "with_nn.csv", delimiter=",", skiprows=1)
    col = {n: data[:, i] for i, n in enumerate(header)}
    for name in ("t", "q_1", "q_2", "dq_1", "tau_1", "tau_friction_2", "f_e", "f_d",
                 "eps_z", "phi_x", "x_x", "x_ref_x"):
        assert name in col
    assert len(data) == 3000 and col["t"][1] == pytest.approx(1e-3)
    m = json.loads((paper_run / "metrics.json").read_text())["cases"]["with_nn"]
    # metrics are recomputable from the log
    assert np.sum((col["x_ref_x"] - col["x_x"]) ** 2) == pytest.approx(m["sse_pos"], rel=1e-5)
    assert np.sum((col["f_e"] - col["f_d"]) ** 2) == pytest.approx(m["sse_fe"], rel=1e-5)


def test_resolved_config_reruns_identically(paper_run, tmp_path):
    out = tmp_path / "again"
    assert main([str(paper_run / "config.resolved.yaml"), "--out", str(out),
                 "--case", "without_nn", "--no-figures"]) == 0
    a = json.loads((paper_run / "metrics.json").read_text())["cases"]["without_nn"]
    b = json.loads((out / "metrics.json").read_text())["cases"]["without_nn"]
    assert a == b


def test_existing_run_folder_needs_force(paper_run, capsys):
    assert main([str(PAPER), "--out", str(paper_run), "--case", "without_nn"]) == 2
    assert "--force" in capsys.readouterr().err


def _write(tmp_path, mutate):
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str((PAPER.parent / cfg["robot"]["urdf"]).resolve())
    mutate(cfg)
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _set(path, value):
    def mutate(cfg):
        node = cfg
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return mutate


@pytest.mark.parametrize("mutate,expect", [
    (_set("wall.Kee1", 1.0), "wall.Kee1: unknown key (did you mean 'Ke1'?)"),
    (_set("wall.Ke1", "stiff"), "wall.Ke1: Input should be a valid number"),
    (_set("wall.Ke1", -5.0), "wall.Ke1: Input should be greater than 0"),
    (_set("simulation.integration_step", 0.0003), "not a whole multiple"),
    (_set("simulation.control_period", 0.0), "simulation.control_period"),
    (_set("estimate.mass_scale", 0.0), "estimate.mass_scale"),
    (_set("task.Md", [2.5]), "Md has 1 values for 2 task axes"),
    (_set("task.force_axes", ["q"]), "unknown axis 'q'"),
    (_set("cases.with_nn.compensator.hidden", 0), "cases.with_nn.compensator.hidden"),
    (_set("cases.with_nn.compensator.etaa", 0.1), "did you mean 'eta'"),
    (_set("robot.tool_frame", "tol"), "unknown frame 'tol' (did you mean 'tool'?)"),
    (_set("robot.urdf", "/nope.urdf"), "URDF file not found"),
    (_set("task.start.position", [2.0, 0.0, 0.0]), "cannot reach"),
])
def test_config_errors_one_line(tmp_path, capsys, mutate, expect):
    path = _write(tmp_path, mutate)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert expect in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_missing_config_and_yaml_syntax(tmp_path, capsys):
    assert main([str(tmp_path / "none.yaml")]) == 2
    assert "config file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nwall: [1, 2\n")
    assert main([str(bad)]) == 2
    assert "YAML syntax error" in capsys.readouterr().err


def test_yaml_error_names_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nwall:\n  Ke1: 1\n   Ke2: 2\n")
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert "YAML syntax error" in err and "line 4" in err


def test_console_script_installed():
    out = subprocess.run([sys.executable, "-m", "hybrid_impedance.cli", "--help"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "hic-run" in out.stdout


def test_simulation_import_loads_no_plotting():
    code = ("import sys, hybrid_impedance.simulation.loop, hybrid_impedance.experiment.run; "
            "print('matplotlib' in sys.modules, 'meshcat' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.split() == ["False", "False"]
