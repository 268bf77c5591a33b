"""Sweeps: points, where values go, validation, and the same table locally and on Dask."""

import csv
import json

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli.sweep import main
from hybrid_impedance.errors import ConfigError
from hybrid_impedance.schema.config import parse_config
from hybrid_impedance.studies.sweep import apply_assignments, load_sweep, make_points, parse_sweep

from .conftest import PAPER, ROOT

# A small sweep of the paper's task, 0.3 s per run. The two parameters share a
# group, so they vary together: 4 points, two of which fail in different ways.
SMALL = {
    "name": "small",
    "config": str(PAPER),
    "overrides": {"simulation.duration": 0.3},
    "parameters": [
        {"key": "task.start.position.2", "values": [0.0, 0.05, 0.05, 2.0], "group": "g"},
        {"key": "wall.Ke1", "values": [1.0e4, 2.0e4, -1.0, 1.0e4], "group": "g"},
    ],
}


def _read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "small.yaml").write_text(yaml.safe_dump(SMALL))
    out = d / "local"
    code = main([str(d / "small.yaml"), "--out", str(out), "--workers", "2", "--no-progress"])
    assert code == 3  # some points failed, on purpose
    return out


def test_table_rows_and_failures(local_run):
    rows = _read_csv(local_run / "results.csv")
    assert [(r["point"], r["case"]) for r in rows] == [
        (str(p), c) for p in range(4) for c in ("without_nn", "with_nn")]
    by = {(int(r["point"]), r["case"]): r for r in rows}
    for p in (0, 1):
        for c in ("without_nn", "with_nn"):
            r = by[p, c]
            assert r["status"] == "ok" and r["error"] == "" and r["samples"] == "300"
            assert np.isfinite(float(r["sse_pos"]))
        # the network still cuts the position error at each good point
        assert float(by[p, "with_nn"]["sse_pos"]) < 0.01 * float(by[p, "without_nn"]["sse_pos"])
    # the swept values are in the table, the stiffness really changed the wall
    assert by[1, "with_nn"]["wall.Ke1"] == "20000.0"
    assert by[1, "with_nn"]["task.start.position.2"] == "0.05"
    # point 2: an invalid value, recorded (not run) with the key it names
    for c in ("without_nn", "with_nn"):
        assert by[2, c]["status"] == "error" and by[2, c]["error_type"] == "ConfigError"
        assert "wall.Ke1" in by[2, c]["error"] and "greater than 0" in by[2, c]["error"]
        assert by[2, c]["sse_pos"] == ""
    # point 3: an unreachable start, failed in the worker
    for c in ("without_nn", "with_nn"):
        assert by[3, c]["status"] == "error" and by[3, c]["error_type"] == "ReachabilityError"
        assert "cannot reach" in by[3, c]["error"]


def test_folder_contents(local_run):
    files = {p.name for p in local_run.iterdir()}
    assert {"results.csv", "results.parquet", "summary.png", "meta.json", "sweep.yaml",
            "base_config.yaml"} <= files
    assert "PARTIAL" not in files and "rows.jsonl" not in files
    assert not local_run.with_name("local.partial").exists()
    meta = json.loads((local_run / "meta.json").read_text())
    assert meta["rows"] == 8 and meta["rows_ok"] == 4 and meta["executor"]["workers"] == 2


def test_parquet_equals_csv(local_run):
    import pyarrow.parquet as pq  # a test dependency: missing, this fails (never skips)
    t = pq.read_table(local_run / "results.parquet").to_pylist()
    rows = _read_csv(local_run / "results.csv")
    assert len(t) == len(rows)
    for a, b in zip(t, rows):
        assert a["case"] == b["case"] and a["status"] == b["status"]
        if b["sse_fe"]:
            assert a["sse_fe"] == float(b["sse_fe"])  # exactly: repr round-trips
        else:
            assert a["sse_fe"] is None


def test_dask_cluster_gives_the_same_table(local_run, tmp_path):
    """The sweep folder's own sweep.yaml, rerun on a real LocalCluster, gives the
    local run's table: the same rows, bit-identical metrics and errors."""
    import distributed  # a test dependency: missing, this fails (never skips)
    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        code = main([str(local_run / "sweep.yaml"), "--out", str(out),
                     "--scheduler", cluster.scheduler_address, "--no-progress",
                     "--no-figure"])
    assert code == 3
    a, b = _read_csv(local_run / "results.csv"), _read_csv(out / "results.csv")
    assert list(a[0]) == list(b[0])
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in a]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in b]
    meta = json.loads((out / "meta.json").read_text())
    assert meta["executor"]["scheduler"] == cluster.scheduler_address


# --- where the values go ---------------------------------------------------


def test_value_goes_on_top_of_every_merged_case():
    raw = yaml.safe_load(PAPER.read_text())
    # the with_nn case sets eta itself; a swept eta still wins in every case
    data = apply_assignments(raw, [("compensator.eta", 0.3), ("task.Kd.1", 100.0),
                                   ("cases.with_nn.wall.Ke2", 5.0e3)])
    cfg = parse_config(data, PAPER.parent)
    assert cfg.cases["with_nn"].compensator.eta == 0.3
    assert cfg.cases["without_nn"].compensator.type == "none"  # eta means nothing there
    assert cfg.cases["with_nn"].compensator.hidden == 10  # the rest of the case is kept
    assert cfg.cases["with_nn"].compensator.type == "nn"
    for c in cfg.cases.values():
        assert c.task.Kd == [250.0, 100.0]
    assert cfg.cases["with_nn"].wall.Ke2 == 5.0e3
    assert cfg.cases["without_nn"].wall.Ke2 == 1.0e4
    assert raw["cases"]["with_nn"]["compensator"]["eta"] == 0.08  # input untouched


def test_config_without_cases_gets_its_default_case():
    raw = yaml.safe_load(PAPER.read_text())
    raw.pop("cases")
    raw.pop("compare")
    cfg = parse_config(apply_assignments(raw, [("wall.Ke1", 7.0)]), PAPER.parent)
    assert list(cfg.cases) == ["default"] and cfg.cases["default"].wall.Ke1 == 7.0


def _spec(**kw):
    d = {"config": str(PAPER), "parameters": [{"key": "wall.Ke1", "values": [1.0e4]}]}
    d.update(kw)
    return d


def test_grid_is_a_product_over_groups_first_slowest():
    s = parse_sweep(_spec(parameters=[
        {"name": "scale", "keys": ["estimate.mass_scale", "estimate.inertia_scale"],
         "linspace": [1.0, 1.5, 3]},
        {"key": "compensator.init.seed", "range": [2]},
        {"key": "wall.Ke1", "values": [1e3, 1e4, 1e5], "group": "wall"},
        {"key": "wall.Be", "logspace": [10.0, 1000.0, 3], "group": "wall"},
    ]))
    assert len(s.points) == 3 * 2 * 3
    assert s.points[0] == {"scale": 1.0, "compensator.init.seed": 0, "wall.Ke1": 1e3,
                           "wall.Be": 10.0}
    assert s.points[1]["wall.Ke1"] == 1e4 and s.points[1]["wall.Be"] == 100.0
    assert s.points[3]["compensator.init.seed"] == 1
    assert s.points[-1] == {"scale": 1.5, "compensator.init.seed": 1, "wall.Ke1": 1e5,
                            "wall.Be": 1000.0}
    assert [p["scale"] for p in s.points[::6]] == [1.0, 1.25, 1.5]  # noise rounded off
    cfg = parse_config(s.point_config(17), PAPER.parent)
    est = cfg.cases["without_nn"].estimate
    assert est.mass_scale == est.inertia_scale == 1.5 and est.com_scale == 1.2


def test_monte_carlo_is_seeded_and_streams_are_per_parameter():
    params = [{"key": "wall.Ke1", "loguniform": [1e3, 1e5]},
              {"key": "compensator.init.seed", "integers": [0, 3]}]
    a = make_points(parse_sweep(_spec(method="monte_carlo", samples=50, seed=7,
                                      parameters=params)).spec)
    b = make_points(parse_sweep(_spec(method="monte_carlo", samples=50, seed=7,
                                      parameters=params)).spec)
    c = make_points(parse_sweep(_spec(method="monte_carlo", samples=50, seed=8,
                                      parameters=params)).spec)
    d = make_points(parse_sweep(_spec(method="monte_carlo", samples=50, seed=7,
                                      parameters=params[:1])).spec)
    assert a == b and a != c
    assert [p["wall.Ke1"] for p in a] == [p["wall.Ke1"] for p in d]
    ke = np.array([p["wall.Ke1"] for p in a])
    assert np.all((ke >= 1e3) & (ke <= 1e5)) and len(set(ke)) == 50
    assert {p["compensator.init.seed"] for p in a} == {0, 1, 2, 3}


def test_invalid_points_are_found_up_front():
    s = parse_sweep(_spec(parameters=[{"key": "compensator.hidden", "values": [4, 0, 8]}]))
    assert list(s.invalid) == [1]
    etype, msg = s.invalid[1]
    assert etype == "ConfigError" and "compensator.hidden" in msg


# --- validation ------------------------------------------------------------


@pytest.mark.parametrize("spec,expect", [
    (_spec(parameters=[{"key": "estimate.mass_scal", "values": [1.0]}]),
     "parameters.0.key: unknown config key 'estimate.mass_scal' "
     "(did you mean 'estimate.mass_scale'?)"),
    (_spec(overrides={"simulation.duraton": 0.3}),
     "did you mean 'simulation.duration'?"),
    (_spec(paramters=[]), "paramters: unknown key (did you mean 'parameters'?)"),
    (_spec(parameters=[{"key": "wall.Ke1", "valeus": [1.0]}]),
     "parameters[0].valeus: unknown key (did you mean 'values'?)"),
    (_spec(parameters=[{"key": "wall.Ke1", "uniform": [1.0, 2.0]}]),
     "'uniform' is not a grid generator"),
    (_spec(method="monte_carlo", parameters=[{"key": "wall.Ke1", "uniform": [1.0, 2.0]}]),
     "samples: a monte_carlo sweep needs 'samples: N'"),
    (_spec(parameters=[{"key": "wall.Ke1", "values": [1.0], "linspace": [1, 2, 3]}]),
     "exactly one generator"),
    (_spec(parameters=[{"key": "wall.Ke1", "keys": ["wall.Ke2"], "values": [1.0]}]),
     "exactly one of 'key' or 'keys'"),
    (_spec(parameters=[{"key": "wall.Ke1.0", "values": [1.0]}]), "'wall.Ke1' is not a list"),
    (_spec(parameters=[{"key": "task.Kd.5", "values": [1.0]}]), "index 5 is out of range"),
    (_spec(parameters=[{"key": "cases.with_n.compensator.eta", "values": [0.1]}]),
     "no case 'with_n' (did you mean 'with_nn'?)"),
    (_spec(overrides={"wall.Ke1": 5.0}), "'wall.Ke1' is already set by overrides.wall.Ke1"),
    (_spec(parameters=[{"key": "wall.Ke1", "values": [1.0], "name": "status"}]),
     "'status' is a column of the table"),
    (_spec(cases=["with_n"]), "no case 'with_n' in paper.yaml (did you mean 'with_nn'?)"),
    (_spec(summary={"x": "wall.ke1"}), "summary.x: no parameter 'wall.ke1'"),
    (_spec(config="nope.yaml"), "base config not found"),
    (_spec(parameters=[{"key": "wall.Ke1", "values": [1.0, 2.0], "group": "a"},
                       {"key": "wall.Ke2", "values": [1.0], "group": "a"}]),
     "group 'a' mixes parameters with 2 and 1 values"),
    (_spec(parameters=[{"key": "wall.Ke1", "values": [-1.0]}]),
     "no point of the sweep gives a valid config; point 0: cases.without_nn.wall.Ke1"),
    (_spec(parameters=[{"key": "name", "values": ["x"]}]), "unknown config key 'name'"),
])
def test_sweep_errors(spec, expect):
    with pytest.raises(ConfigError) as exc:
        parse_sweep(spec, ROOT)
    assert expect in str(exc.value)
    assert "\n" not in str(exc.value)


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_spec(parameters=[{"key": "wall.Kee1", "values": [1.0]}])))
    assert main([str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'wall.Ke1'" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.partial").exists()
    assert main([str(tmp_path / "none.yaml")]) == 2
    assert "sweep file not found" in capsys.readouterr().err
    bad.write_text("config: x\nparameters: [1, 2\n")
    assert main([str(bad)]) == 2
    assert "YAML syntax error" in capsys.readouterr().err


def test_shipped_sweep_and_dry_run(capsys):
    s = load_sweep(ROOT / "configs" / "sweep_uncertainty.yaml")
    assert [p["model_scale"] for p in s.points] == [1.0, 1.1, 1.2, 1.3, 1.4, 1.5]
    assert s.cases == ["without_nn", "with_nn"] and not s.invalid
    cfg = parse_config(s.point_config(5), s.config_path.parent)
    for c in cfg.cases.values():
        e = c.estimate
        assert e.mass_scale == e.com_scale == e.inertia_scale == 1.5
    assert main([str(ROOT / "configs" / "sweep_uncertainty.yaml"), "--dry-run"]) == 0
    assert "6 point(s) × 2 case(s)" in capsys.readouterr().out


def test_point_with_the_base_values_equals_hic_runs_experiment(local_run):
    """Point 0 sets the base config's own values: its rows must be the plain
    experiment's metrics, exactly (the sweep adds nothing to a run)."""
    from hybrid_impedance.experiment.run import run_experiment

    raw = yaml.safe_load(PAPER.read_text())
    raw["simulation"]["duration"] = 0.3
    runs = run_experiment(parse_config(raw, PAPER.parent))
    rows = [r for r in _read_csv(local_run / "results.csv") if r["point"] == "0"]
    for r in rows:
        m = runs[r["case"]].metrics
        for key in ("sse_pos", "sse_vel", "sse_fe", "max_abs_fe_error", "eps_final_rms"):
            assert float(r[key]) == m[key]
        assert int(r["samples"]) == m["samples"] and r["completed"] == str(m["completed"])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_diverging_run_is_a_fault_row_with_its_samples():
    """A learning rate far too high blows the network up: the per-cycle limits
    stop the run on a diverging torque command, and the row keeps the metrics
    of the samples it has."""
    from hybrid_impedance.studies.sweep import run_point

    s = parse_sweep(_spec(cases=["without_nn", "with_nn"],
                          overrides={"simulation.duration": 0.05,
                                     "compensator.init.method": "random"},
                          parameters=[{"key": "cases.with_nn.compensator.eta",
                                       "values": [1.0e5]}]))
    ok, bad = run_point(s.payload(0))
    assert ok["status"] == "ok" and ok["samples"] == 50 and ok["completed"] is True
    assert bad["status"] == "fault" and bad["error_type"] == "SimulationFault"
    assert "torque_divergence" in bad["error"] and bad["completed"] is False
    assert 0 < bad["samples"] < 50


def test_error_rows_keep_a_multiline_message_on_one_line():
    from hybrid_impedance.studies.sweep import failed_rows

    (row,) = failed_rows({"point": 3, "cases": ["c"]},
                         RuntimeError("Error during deserialization.\n\n  This frequently "
                                      "occurs if the environments differ."))
    assert row["error"] == ("Error during deserialization. This frequently occurs if the "
                            "environments differ.")
    assert row["error_type"] == "RuntimeError" and row["point"] == 3 and row["case"] == "c"


def test_a_sweep_over_a_text_value_draws_categorical_x(tmp_path):
    """summary.x naming a text parameter (the estimator): the figure's x axis is its values."""
    spec = {
        "name": "by_estimator",
        "config": str(PAPER),
        "cases": ["without_nn"],
        "overrides": {"simulation.duration": 0.05},
        "parameters": [{"name": "estimator", "key": "sensors.acceleration.estimator",
                        "values": ["kalman", "ideal", "finite_difference"]}],
        "summary": {"x": "estimator", "metrics": ["sse_pos", "sse_fe"]},
    }
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    assert main([str(tmp_path / "s.yaml"), "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    assert (out / "summary.png").stat().st_size > 0
    rows = _read_csv(out / "results.csv")
    assert [r["estimator"] for r in rows] == ["kalman", "ideal", "finite_difference"]
    assert all(r["status"] == "ok" for r in rows)


def test_sweep_figure_places_text_values_in_the_order_of_the_points(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from hybrid_impedance.viz import summary

    rows = [{"point": p, "case": "c", "status": "ok", "rule": v, "m": 1.0 + p}
            for p, v in ((2, "projection"), (0, "sigma_modification"), (1, "backprop"),
                         (3, "backprop"))]
    seen = {}
    real_save = summary.save_figure
    summary.save_figure = lambda fig, path: seen.setdefault("fig", fig) and path
    try:
        summary.sweep_figure(rows, "rule", ["m"], ["c"], tmp_path / "f.png")
    finally:
        summary.save_figure = real_save
    ax = seen["fig"].axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == [
        "sigma_modification", "backprop", "projection"]
    xs = ax.lines[0].get_xdata()
    assert sorted(xs.tolist()) == [0.0, 1.0, 1.0, 2.0]
