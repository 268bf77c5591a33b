"""The library API: the same numbers and files as hic-run, custom pieces, clear errors."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import hybrid_impedance as hi
from hybrid_impedance.cli import main
from hybrid_impedance.errors import (
    ConfigError,
    ReachabilityError,
    RunFolderError,
    RunFolderExistsError,
)
from hybrid_impedance.experiment.run import run_case

from .conftest import ROOT, UR5_WALL, short_case

HALF_PI = np.pi / 2


def _ur5_wall(duration=0.3, task=None, simulation=None, **changes):
    """configs/ur5_wall.yaml, written with the API (``task``, ``simulation``: changed keys)."""
    arm = hi.load_urdf(hi.example_robot_data_path("ur_description/urdf/ur5_robot.urdf"), "tool0",
                       package_dirs=[hi.example_robot_data_dir()])
    task_kw = dict(
        force_axes=["z"], impedance_axes=["x", "y", "rx", "ry", "rz"],
        Md=[2.5, 2.5, 2.5, 0.1, 0.1, 0.1], Kd=[250.0, 250.0, 250.0, 10.0, 10.0, 10.0],
        start=hi.Pose([0.5, 0.1, 0.45], rpy=[HALF_PI, 0.0, HALF_PI]),
        seed_posture=[0.0, -1.57, 1.57, 0.0, 1.57, 0.0],
        motion=hi.Line(hi.Pose([0.5, -0.1, 0.3], rpy=[HALF_PI, 0.3, HALF_PI]), duration=3.0),
        force=hi.Ramp(10.0, duration=3.0))
    kw = dict(
        name="ur5_wall",
        robot=hi.Robot.of(arm, hi.Friction([2.0, 2.0, 2.0, 1.0, 1.0, 1.0],
                                           [2.0, 2.0, 2.0, 1.0, 1.0, 1.0], 0.1)),
        wall=hi.Wall(point=[0.5, 0.0, 0.0], normal=[-1.0, 0.0, 0.0], tangent=[0.0, 0.0, 1.0],
                     Ke1=10000.0, Ke2=10000.0, Be=100.0),
        task=hi.Task(**dict(task_kw, **(task or {}))),
        estimate=hi.Perturbation.uniform(1.2),
        simulation=hi.Simulation(**dict(dict(duration=duration), **(simulation or {}))),
    )
    kw.update(changes)
    return hi.ContactExperiment(**kw)


CASES = {"without_nn": hi.NoCompensation(), "with_nn": hi.NeuralNetwork(hidden=10, eta=0.08)}


def test_api_and_cli_write_identical_files(tmp_path):
    run = _ur5_wall().run_cases(CASES)
    api_dir = run.save(tmp_path / "api", figures=False)
    # hic-run on the config the API wrote repeats the run file for file
    assert main([str(api_dir / "config.resolved.yaml"), "--out", str(tmp_path / "cli"),
                 "--no-figures"]) == 0
    for name in ("without_nn.csv", "with_nn.csv", "config.resolved.yaml",
                 "with_nn_events.json"):
        assert (api_dir / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    a = json.loads((api_dir / "metrics.json").read_text())
    b = json.loads((tmp_path / "cli" / "metrics.json").read_text())
    assert a == b and len(a["config_sha256"]) == 64
    for tag in ("initial", "final"):
        wa = np.load(api_dir / f"with_nn_weights_{tag}.npz")
        wb = np.load(tmp_path / "cli" / f"with_nn_weights_{tag}.npz")
        assert all(np.array_equal(wa[k], wb[k]) for k in ("W1", "B1", "W2", "B2"))


def test_api_matches_the_shipped_yaml():
    """The API experiment above and configs/ur5_wall.yaml are the same experiment."""
    a = run_case(short_case(UR5_WALL, "without_nn", 0.3)).result
    b = _ur5_wall().run().result
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)


def test_run_cases_shares_the_uncompensated_run():
    exp = _ur5_wall(0.1)
    run = exp.run_cases(CASES)
    assert run.cases["without_nn"].result is exp.baseline()
    assert run.cases["with_nn"].training_losses[-1] < run.cases["with_nn"].training_losses[0]
    assert "SSE(rot)" in run.table() and "ratio without_nn / with_nn" in run.table()


class _Wiggle:
    """A custom pose reference: sideways sine on the wall."""

    def sample(self, t, p_start, R_start):
        N, w, amp = len(t), 2 * np.pi, 0.01
        p = np.tile(p_start, (N, 1))
        v, a = np.zeros((N, 6)), np.zeros((N, 6))
        p[:, 1] += amp * np.sin(w * t)
        v[:, 1] = amp * w * np.cos(w * t)
        a[:, 1] = -amp * w**2 * np.sin(w * t)
        return p, np.tile(R_start, (N, 1, 1)), v, a


def test_custom_reference_and_compensator(tmp_path):
    exp = _ur5_wall(0.2, task=dict(motion=_Wiggle()))
    nn = hi.NeuralCompensator(hi.NetworkWeights.random(6, 5, np.random.default_rng(3)))
    run = exp.run_cases({"plain": hi.NoCompensation(), "mine": nn})
    r = run.cases["plain"].result
    assert r.p_ref[:, 1].max() - r.p_ref[:, 1].min() > 0.009   # the wiggle is followed
    assert run.config is None                       # no YAML form for a custom reference
    out = run.save(tmp_path / "custom")
    files = {p.name for p in out.iterdir()}
    assert "config.resolved.yaml" not in files
    assert {"plain.csv", "mine.csv", "metrics.json", "mine_weights_final.npz",
            "figures"} <= files
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["config_sha256"] is None and set(meta["cases"]) == {"plain", "mine"}


def test_existing_run_folder_is_kept(tmp_path):
    out = tmp_path / "keep"
    out.mkdir()
    (out / "precious.txt").write_text("x")
    run = _ur5_wall(0.02).run_cases({"a": hi.NoCompensation()})
    with pytest.raises(RunFolderExistsError, match="force=True"):
        run.save(out)
    assert (out / "precious.txt").read_text() == "x"
    # force replaces only a run folder: not one that holds something else
    with pytest.raises(RunFolderError, match="is not a hic-run folder"):
        run.save(out, force=True, figures=False)
    assert (out / "precious.txt").read_text() == "x"
    (out / "metrics.json").write_text("{}")
    run.save(out, force=True, figures=False)
    assert not (out / "precious.txt").exists() and (out / "a.csv").exists()


@pytest.mark.parametrize("change,error,match", [
    (dict(task=dict(seed_posture=[0.0] * 5)), ConfigError,
     "task.seed_posture: needs 6 joint values"),
    (dict(task=dict(start=hi.Pose([2.0, 0.0, 0.45]))), ReachabilityError,
     "cannot reach the pose"),
    (dict(wall=hi.FreeSpace()), ConfigError, "task.frame: FreeSpace is not a plane"),
    (dict(estimate=hi.Perturbation(mass_scale=[1.0, 2.0])), ConfigError,
     "estimate.mass_scale: needs 1 or 6 values"),
    (dict(simulation=dict(control_period=0.001, integration_step=0.0003)), ConfigError,
     "not a whole multiple"),
])
def test_bad_input_is_named(change, error, match):
    with pytest.raises(error, match=match):
        _ur5_wall(0.02, **change).run()


def test_bad_pieces_are_named():
    with pytest.raises(ConfigError, match="pose.position: needs 3"):
        hi.Pose([0.0, 1.0])
    with pytest.raises(ConfigError, match="compensator.init.method"):
        hi.NeuralNetwork(init="ofline")
    with pytest.raises(ConfigError, match="motion.duration"):
        hi.Line(hi.Pose([0, 0, 0]), duration=0.0)
    with pytest.raises(ConfigError, match="task: Md has 5 values for 6 task axes"):
        hi.Task(force_axes=["z"], impedance_axes=["x", "y", "rx", "ry", "rz"], Md=[1.0] * 5,
                Kd=[1.0] * 5, start=hi.Pose([0, 0, 0]), seed_posture=[0.0])
    nn = hi.NeuralCompensator(hi.NetworkWeights.random(2, 5, np.random.default_rng(0)))
    with pytest.raises(ConfigError, match="compensator has 2 outputs, the task has 6"):
        _ur5_wall(0.02).run(nn)


def test_config_path_and_api_agree_with_the_network():
    """hic-run's path (run_case on the YAML) and the API agree on the with-NN case too."""
    cfg = short_case(UR5_WALL, "with_nn", 0.1)
    assert run_case(cfg).metrics == _ur5_wall(0.1).run(CASES["with_nn"]).metrics


def test_every_example_runs_headless(tmp_path):
    """Each script in examples/ runs with a short duration, writes its run folder and figures."""
    scripts = sorted((ROOT / "examples").glob("*.py"))
    assert scripts
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    for script in scripts:
        out = tmp_path / script.stem
        proc = subprocess.run([sys.executable, str(script), "--duration", "0.3", "--out",
                               str(out)], capture_output=True, text=True, env=env, cwd=tmp_path,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert (out / "metrics.json").is_file() and any((out / "figures").glob("*.png"))
