"""Plug-ins by name: the registries, and docs/api.md's five example files installed.

The examples are read from docs/api.md (each ``# file: <name>.py`` block), written
into a temporary site directory with a ``*.dist-info`` whose ``entry_points.txt``
registers them in the standard groups, and run from YAML by ``hic-run`` in a
subprocess whose ``sys.path`` has that directory: the same discovery
(``importlib.metadata.entry_points``) an installed package gets. These are the
recipes of CONTRIBUTING.md, exercised.
"""

from __future__ import annotations

import csv
import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import hybrid_impedance as hi
from hybrid_impedance import registry
from hybrid_impedance.errors import ConfigError, PluginError
from hybrid_impedance.registry import Entry, Registry
from hybrid_impedance.schema.base import PosFloat, Spec

from .conftest import PUMA, ROOT

DOC = ROOT / "docs" / "api.md"

#: each example file of docs/api.md: (entry-point group, entry name)
RECIPES = {
    "hic_eps_integral.py": ("hybrid_impedance.compensators", "eps_integral"),
    "hic_leaky_integral.py": ("hybrid_impedance.compensators", "leaky_integral"),
    "hic_hunt_crossley.py": ("hybrid_impedance.environments", "hunt_crossley"),
    "hic_hunt_crossley_law.py": ("hybrid_impedance.contact_laws", "hunt_crossley"),
    "hic_torque_gain.py": ("hybrid_impedance.plants", "torque_gain"),
    "hic_ema.py": ("hybrid_impedance.estimators", "ema"),
    "hic_ft_scale.py": ("hybrid_impedance.sensors", "ft_scale"),
    "hic_press_harder.py": ("hybrid_impedance.scenarios", "press_harder"),
}

#: The built-in compensators, in registration order (the messages list them so).
BUILTIN_COMPENSATORS = ("none, nn, momentum_observer, disturbance_observer, time_delay, "
                        "adaptive, rbf, identified, force_integral, eso")


def recipe_files() -> dict[str, str]:
    """File name → source of each ``# file: <name>`` python block of docs/api.md."""
    return dict(re.findall(r"```python\n# file: (\S+)\n(.*?)```", DOC.read_text(), re.S))


def install(site: Path, files: dict[str, str], name: str = "hic-recipes") -> Path:
    """A distribution in ``site``: the modules and a dist-info with their entry points."""
    site.mkdir(parents=True, exist_ok=True)
    for fname, code in files.items():
        (site / fname).write_text(code)
    info = site / f"{name.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    groups: dict[str, list[str]] = {}
    for fname in files:
        if fname in RECIPES:
            group, entry = RECIPES[fname]
            groups.setdefault(group, []).append(f"{entry} = {fname[:-3]}:ENTRY")
    (info / "entry_points.txt").write_text(
        "".join(f"[{g}]\n" + "\n".join(lines) + "\n\n" for g, lines in groups.items()))
    return site


def hic_run(site: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]))
    return subprocess.run([sys.executable, "-m", "hybrid_impedance.cli", *args],
                          capture_output=True, text=True, env=env, timeout=600)


WALL = {"point": [0.432, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "tangent": [0.0, 0.0, 1.0]}


def config(wall: dict, cases: dict, duration: float = 1.0) -> dict:
    """The paper's task held still while the force ramps to 10 N in 0.3 s."""
    return {
        "name": "plugins",
        "robot": {"urdf": str(PUMA), "tool_frame": "tool"},
        "wall": dict(WALL, **wall),
        "task": {"force_axes": ["z"], "impedance_axes": ["x"], "Md": [2.5, 2.5],
                 "Kd": [250.0, 250.0], "start": {"position": [0.432, 0.0, 0.0]},
                 "seed_posture": [-1.0, 2.0], "force": {"end": 10.0, "duration": 0.3}},
        "simulation": {"duration": duration},
        "cases": cases,
    }


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.reader(f))
    return {k: np.array([float(r[i]) for r in rows[1:]]) for i, k in enumerate(rows[0])}


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    files = recipe_files()
    assert set(files) == set(RECIPES), "docs/api.md's files are the recipes"
    return install(tmp_path_factory.mktemp("site"), files)


@pytest.fixture(scope="module")
def plugin_runs(site, tmp_path_factory):
    """hic-run on two configs that choose every plug-in, with its own options."""
    tmp = tmp_path_factory.mktemp("runs")
    mls = {"Ke1": 1e4, "Ke2": 1e4, "Be": 100.0}
    a = config(mls, {"base": {}, "integral": {"compensator": {"type": "eps_integral",
                                                              "gain": 0.02}},
                     "leaky": {"compensator": {"type": "leaky_integral", "gain": 0.02}},
                     "gain_one": {"plant": {"engine": "torque_gain", "gain": 1.0}},
                     "ema": {"sensors": {"acceleration": {"estimator": "ema", "weight": 0.5}}},
                     "ft_twice": {"sensors": {"type": "ft_scale", "gain": 2.0}}})
    b = config({"model": "hunt_crossley", "K": 1e6, "B": 0.1, "n": 1.5}, {"hc": {}})
    out = {}
    for key, cfg in (("a", a), ("b", b)):
        path = tmp / f"{key}.yaml"
        path.write_text(yaml.safe_dump(cfg))
        proc = hic_run(site, str(path), "--no-figures", "--out", str(tmp / key))
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[key] = tmp / key
    return out


def test_every_plugin_runs_from_yaml(plugin_runs):
    metrics = json.loads((plugin_runs["a"] / "metrics.json").read_text())["cases"]
    metrics.update(json.loads((plugin_runs["b"] / "metrics.json").read_text())["cases"])
    assert set(metrics) == {"base", "integral", "leaky", "gain_one", "ema", "ft_twice", "hc"}
    assert all(m["completed"] for m in metrics.values())
    saved = yaml.safe_load((plugin_runs["a"] / "config.resolved.yaml").read_text())
    assert saved["cases"]["integral"]["compensator"] == {"type": "eps_integral", "gain": 0.02}


def test_plugins_do_what_they_say(plugin_runs):
    a = {c: read_csv(plugin_runs["a"] / f"{c}.csv")
         for c in ("base", "integral", "gain_one", "ema", "ft_twice")}
    base = a["base"]
    # a unit torque gain is our plant through the plant protocol: the same run
    for col in ("q_1", "q_2", "tau_1", "f_e_z"):
        np.testing.assert_allclose(a["gain_one"][col], base[col], rtol=1e-8, atol=1e-10)
    # the integrating compensator's Φ moves; the filtered ε differs from the ideal one
    assert np.abs(a["integral"]["phi_z"]).max() > 0 and not np.any(base["phi_z"])
    assert not np.allclose(a["ema"]["eps_z"], base["eps_z"])
    # the force loop regulates the measured force: a sensor that reads twice the
    # wrench leaves the true force (logged) short of f_d = 10 N, above f_d / 2 (eq 15
    # feeds the measured wrench forward, so the arm pushes harder than the loop alone)
    assert base["f_e_z"][-1] == pytest.approx(10.0, rel=0.05)
    assert 5.0 < a["ft_twice"]["f_e_z"][-1] < 8.0
    # any wall: the Hunt-Crossley contact reaches the desired force too
    hc = read_csv(plugin_runs["b"] / "hc.csv")
    assert hc["f_e_z"][-1] == pytest.approx(10.0, rel=0.05)


def test_a_compiled_plugin_runs_its_kernel_and_equals_its_python_step(site, plugin_runs):
    """docs/api.md's compiled plug-in: its kernel runs (not its step), and equals its step.

    On the compiled path the controller calls the form's kernel between its own
    kernels and never the Python step; under ``python_reference()`` the step runs
    instead, and the two runs agree (the same equation, in numba and in numpy).
    """
    from hybrid_impedance.control.compensators import python_reference
    from hybrid_impedance.experiment.build import build_case

    from .conftest import PAPER, short_case

    sys.path.insert(0, str(site))
    try:
        import hic_leaky_integral as mod
    finally:
        sys.path.remove(str(site))
    sc = build_case(short_case(PAPER, "without_nn", 0.4))
    calls: list[int] = []

    class Counted(mod.LeakyIntegralCompensator):
        def step(self, inp):
            calls.append(1)
            return super().step(inp)

    fast = sc.run(Counted(sc.task.m, 0.5, 0.999))
    assert fast.completed and not calls and np.abs(fast.phi).max() > 0
    with python_reference():
        slow = sc.run(Counted(sc.task.m, 0.5, 0.999))
    assert len(calls) == len(slow.t)
    for name in ("phi", "tau", "f_e", "q"):
        np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    # and from YAML, installed by its entry point: its Φ moves
    leaky = read_csv(plugin_runs["a"] / "leaky.csv")
    assert np.abs(leaky["phi_z"]).max() > 0


def test_scenario_and_compensator_plugins_run_in_hic_bench(site, tmp_path):
    """docs/api.md's scenario and compensator, installed by entry points, run in hic-bench."""
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]))
    bench = [sys.executable, "-m", "hybrid_impedance.cli.bench"]
    listed = subprocess.run(bench + ["--list"], capture_output=True, text=True, env=env,
                            timeout=600)
    assert listed.returncode == 0 and "press_harder" in listed.stdout, listed.stderr
    out = tmp_path / "bench"
    proc = subprocess.run(bench + ["--arms", "paper", "--scenarios", "paper", "press_harder",
                                   "--compensators", "none", "time_delay", "eps_integral",
                                   "--quick", "--workers", "1", "--no-progress", "--no-figures",
                                   "--out", str(out)], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    # docs/api.md's compensator plug-in joins the grid by its name, with {type: <name>}
    assert {r["compensator"] for r in rows} == {"none", "time_delay", "eps_integral"}
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    harder = [r for r in rows if r["scenario"] == "press_harder"]
    assert len(harder) == 3
    assert all(json.loads(r["values"]) == {"force_end": 20.0} for r in harder)
    # the doubled ramp (to 20 N in 3 s; its first second here), which time-delay estimation
    # tracks: the force at the end of the run is about twice the paper ramp's
    paper = {r["compensator"]: r for r in rows if r["scenario"] == "paper"}
    td = next(r for r in harder if r["compensator"] == "time_delay")
    assert float(td["fe_tail_min"]) > 1.5 * float(paper["time_delay"]["fe_tail_min"]) > 0
    # the plug-in acted: integrating ε changes the force tracking from none's
    assert float(paper["eps_integral"]["sse_fe"]) != float(paper["none"]["sse_fe"])


def test_a_saved_plugin_config_repeats_the_run(site, plugin_runs, tmp_path):
    out = tmp_path / "again"
    proc = hic_run(site, str(plugin_runs["a"] / "config.resolved.yaml"), "--no-figures",
                   "--out", str(out), "--case", "integral", "--case", "ft_twice")
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in ("integral.csv", "ft_twice.csv"):
        assert (out / name).read_bytes() == (plugin_runs["a"] / name).read_bytes(), name


@pytest.mark.parametrize("case,expect", [
    ({"compensator": {"type": "eps_integrl"}},
     "cases.bad.compensator.type: unknown compensator 'eps_integrl' (did you mean "
     "'eps_integral'?); valid: " + BUILTIN_COMPENSATORS + ", eps_integral"),
    ({"compensator": {"type": "eps_integral", "gain": -1}},
     "cases.bad.compensator.gain: Input should be greater than 0 (got -1)"),
    ({"plant": {"engine": "torque_gain", "gian": 1}},
     "cases.bad.plant.gian: unknown key (did you mean 'gain'?); valid: engine, gain"),
])
def test_plugin_errors_are_one_line_at_their_key(site, tmp_path, case, expect):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(config({"Ke1": 1e4, "Ke2": 1e4, "Be": 100.0},
                                          {"bad": case})))
    proc = hic_run(site, str(path), "--no-figures", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and expect in proc.stderr, proc.stderr


def test_a_plugin_that_fails_to_import_is_one_line(tmp_path):
    site = install(tmp_path / "site", {"hic_broken.py": "import not_a_module\n"}, "hic-broken")
    info = next(site.glob("*.dist-info"))
    (info / "entry_points.txt").write_text("[hybrid_impedance.compensators]\n"
                                           "broken = hic_broken:ENTRY\n")
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(config({"Ke1": 1e4, "Ke2": 1e4, "Be": 100.0}, {"c": {}})))
    proc = hic_run(site, str(path), "--no-figures", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "plug-in 'broken' (hic_broken:ENTRY) failed to load: ModuleNotFoundError" \
        in proc.stderr


# --------------------------------------------------------------------------- in process


def test_an_entry_registered_in_process_is_a_yaml_choice(paper_cfg):
    from typing import Literal

    from hybrid_impedance.schema.config import validate_case

    class Halved(Spec):
        type: Literal["halved"] = "halved"
        gain: PosFloat = 0.5

    def build(spec, ctx):
        return hi.NoCompensator(ctx.m)

    registry.COMPENSATORS.register(Entry("halved", Halved, build))
    try:
        raw = paper_cfg.base.model_dump(mode="json")
        case = validate_case(dict(raw, compensator={"type": "halved", "gain": 0.25}))
        assert case.compensator == Halved(gain=0.25)
        assert case.model_dump(mode="json")["compensator"] == {"type": "halved", "gain": 0.25}
        with pytest.raises(ConfigError, match=r"^compensator.gain: Input should be greater"):
            validate_case(dict(raw, compensator={"type": "halved", "gain": 0}))
    finally:
        registry.COMPENSATORS.unregister("halved")
    unknown = "unknown compensator 'halved'; valid: " + BUILTIN_COMPENSATORS + "$"
    with pytest.raises(ConfigError, match=unknown):
        validate_case(dict(paper_cfg.base.model_dump(mode="json"),
                           compensator={"type": "halved"}))


def test_register_checks_the_entry():
    from typing import Literal

    class Other(Spec):
        type: Literal["other"] = "other"

    with pytest.raises(PluginError, match=r'needs a field type: Literal\["mine"\]'):
        registry.COMPENSATORS.register(Entry("mine", Other, lambda spec, ctx: None))
    with pytest.raises(PluginError, match="'nn' is registered twice"):
        registry.COMPENSATORS.register(Entry("nn", Other, lambda spec, ctx: None))
    with pytest.raises(PluginError, match="must be a hybrid_impedance.registry.Entry"):
        registry.COMPENSATORS.register(Other)  # type: ignore[arg-type]


def test_entry_points_are_loaded_once_on_first_use(tmp_path, monkeypatch):
    from importlib import metadata

    calls = []
    real = metadata.entry_points

    def counting(**kw):
        calls.append(kw)
        return real(**kw)

    monkeypatch.setattr(metadata, "entry_points", counting)
    reg = Registry("compensator", "hybrid_impedance.compensators", "type", "none",
                   registry.CompensatorContext)
    assert calls == []                       # nothing at construction
    reg.names(), reg.spec_types(), reg.names()
    assert calls == [{"group": "hybrid_impedance.compensators"}]


def test_the_choice_lists_are_the_registries_names():
    from typing import get_args

    from hybrid_impedance.control.estimators import ESTIMATORS, AccelerationSpec
    from hybrid_impedance.plants import ENGINES
    from hybrid_impedance.plants.integrators import INTEGRATOR_NAMES, SCHEMES
    from hybrid_impedance.plants.pinocchio import INTEGRATORS

    assert registry.ESTIMATORS.names()[:4] == ESTIMATORS
    assert registry.PLANTS.names()[:2] == ENGINES
    assert registry.ENVIRONMENTS.names()[:2] == get_args(hi.Wall.model_fields["model"].annotation)
    assert registry.COMPENSATORS.names()[:2] == ("none", "nn")
    assert registry.SENSORS.names()[:1] == ("standard",)
    # the integrator names: one Literal; the Pinocchio plant implements each of them
    assert tuple(SCHEMES) == INTEGRATOR_NAMES and set(INTEGRATORS) == set(INTEGRATOR_NAMES)
    assert get_args(hi.Simulation.model_fields["integrator"].annotation) == INTEGRATOR_NAMES
    assert AccelerationSpec().estimator in ESTIMATORS
    # the built-in sensors are the loop's Sensor protocol
    assert isinstance(registry.SENSORS.build(hi.SensorSpec(), registry.SensorContext(2, 1e-3)),
                      hi.Sensor)


def test_each_contributing_recipe_names_a_tested_file_and_test():
    """CONTRIBUTING.md's recipes point at docs/api.md's files, which the tests above run."""
    text = (ROOT / "CONTRIBUTING.md").read_text()
    recipes = re.findall(r"^#### (Add .*?)\n(.*?)(?=^#{2,4} )", text, re.S | re.M)
    assert [r[0] for r in recipes] == ["Add a compensator", "Add an environment",
                                       "Add a contact law", "Add a plant",
                                       "Add an estimator or sensor", "Add a benchmark scenario"]
    module = sys.modules[__name__]
    for title, body in recipes:
        files = re.findall(r"`(hic_\w+\.py)`", body)
        tests = re.findall(r"tests/(test_\w+)\.py::(\w+)", body)
        assert files and set(files) <= set(RECIPES), title
        assert tests, title
        for mod, name in tests:
            owner = module if mod == "test_plugins" else importlib.import_module(f"tests.{mod}")
            assert callable(getattr(owner, name, None)), (title, mod, name)
