"""The release: one version everywhere, the CLIs' --version, shipped configs by name."""

import ast
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import hybrid_impedance
from hybrid_impedance.cli import bench as cli_bench
from hybrid_impedance.cli import init as cli_init
from hybrid_impedance.cli import run as cli_run
from hybrid_impedance.cli import sweep as cli_sweep
from hybrid_impedance.errors import ConfigError
from hybrid_impedance.schema.config import resolve_config, shipped_configs, shipped_dir

from . import check_wheel
from .conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - the test extra installs tomli there
    import tomli as tomllib

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


@pytest.mark.parametrize("cli", [cli_run, cli_sweep, cli_init, cli_bench],
                         ids=["hic-run", "hic-sweep", "hic-init", "hic-bench"])
def test_version_flag_of_every_command_line(cli, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"hybrid-impedance {hybrid_impedance.__version__}\n"


def test_version_has_one_source():
    # pyproject.toml states no version of its own: setuptools reads the attribute ...
    project = PYPROJECT["project"]
    assert "version" not in project and "version" in project["dynamic"]
    attr = PYPROJECT["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "hybrid_impedance._version.__version__"
    # ... statically (a literal assignment, so building does not import the package) ...
    tree = ast.parse((ROOT / "hybrid_impedance" / "_version.py").read_text())
    values = [node.value.value for node in tree.body if isinstance(node, ast.Assign)
              and [getattr(t, "id", None) for t in node.targets] == ["__version__"]
              and isinstance(node.value, ast.Constant)]
    assert values == [hybrid_impedance.__version__]
    # ... which is a release version with its own CHANGELOG section.
    major, minor, patch = (int(x) for x in hybrid_impedance.__version__.split("."))
    assert (major, minor, patch) >= (0, 2, 0)
    assert f"## [{hybrid_impedance.__version__}]" in (ROOT / "CHANGELOG.md").read_text()


# --- the shipped configs, by name -------------------------------------------------------

RUN_CONFIGS = sorted(p.stem for p in (ROOT / "configs").glob("*.yaml")
                     if not p.stem.startswith("sweep_"))
SWEEPS = sorted(p.stem for p in (ROOT / "configs").glob("sweep_*.yaml"))


def test_the_clone_ships_its_configs_folder():
    assert shipped_dir() == ROOT / "configs"
    assert {"paper", "ur5_wall", "panda_wall"} <= set(RUN_CONFIGS)
    assert list(shipped_configs()) == RUN_CONFIGS
    assert list(shipped_configs("sweep")) == SWEEPS and "sweep_uncertainty" in SWEEPS
    assert shipped_configs()["paper"] == ROOT / "configs" / "paper.yaml"


def test_a_name_a_file_and_a_file_that_shadows_a_name(tmp_path, monkeypatch):
    assert resolve_config("paper") == ROOT / "configs" / "paper.yaml"
    assert resolve_config("sweep_sensing", "sweep") == ROOT / "configs" / "sweep_sensing.yaml"
    monkeypatch.chdir(ROOT)
    assert resolve_config("configs/ur5_wall.yaml") == Path("configs/ur5_wall.yaml")
    # an existing file is taken as it is, even one named like a shipped config
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text("name: mine\n")
    assert resolve_config("paper") == Path("paper")
    # a folder named like a shipped config does not hide it
    (tmp_path / "ur5_wall").mkdir()
    assert resolve_config("ur5_wall") == ROOT / "configs" / "ur5_wall.yaml"
    # a path is not looked up among the names; the message still gives them
    with pytest.raises(ConfigError) as exc:
        resolve_config("configs/paper.yaml")
    assert str(exc.value) == ("config file not found: configs/paper.yaml; shipped configs go by "
                              f"name: {', '.join(RUN_CONFIGS)} (hic-run --list describes them)")


def test_unknown_name_is_one_line_exit_2_with_the_list(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli_run.main(["papr"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("hic-run: error: config: no file 'papr' and no shipped config")
    assert f"shipped: {', '.join(RUN_CONFIGS)} (hic-run --list" in err
    assert not (tmp_path / "runs").exists()
    assert cli_sweep.main(["sweep_nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"shipped: {', '.join(SWEEPS)} (hic-sweep --list" in err


def test_a_sweep_given_to_hic_run_and_a_config_to_hic_sweep(capsys):
    assert cli_run.main(["sweep_uncertainty"]) == 2
    assert "'sweep_uncertainty' is a shipped sweep; run it with hic-sweep sweep_uncertainty" \
        in capsys.readouterr().err
    assert cli_sweep.main(["paper"]) == 2
    assert "'paper' is a shipped config; run it with hic-run paper" in capsys.readouterr().err


def _first_comment(name):
    line = (ROOT / "configs" / f"{name}.yaml").read_text().splitlines()[0]
    assert line.startswith("# ")
    return line[2:].strip()


@pytest.mark.parametrize("cli, names", [(cli_run, RUN_CONFIGS), (cli_sweep, SWEEPS)],
                         ids=["hic-run", "hic-sweep"])
def test_list_names_and_describes_each_shipped_file(cli, names, capsys):
    assert cli.main(["--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line for line in lines if line and not line.startswith("(")]
    assert [r.split()[0] for r in rows] == names
    for row, name in zip(rows, names):
        assert row.split(None, 1)[1] == _first_comment(name)
    assert lines[-1] == f"(files in {ROOT / 'configs'})"


def test_no_config_and_no_list_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli_run.main([])
    assert exc.value.code == 2
    assert "required: config (or --list)" in capsys.readouterr().err


@pytest.fixture(scope="module")
def clone_run(tmp_path_factory):
    """``hic-run paper --case without_nn`` from a directory outside the clone: metrics.json."""
    cwd = tmp_path_factory.mktemp("elsewhere")
    old = os.getcwd()
    os.chdir(cwd)
    try:
        assert cli_run.main(["paper", "--case", "without_nn", "--no-figures"]) == 0
    finally:
        os.chdir(old)
    out = cwd / "runs" / "paper"
    return dict(json.loads((out / "metrics.json").read_text()),
                resolved=(out / "config.resolved.yaml").read_text())


def test_a_shipped_name_runs_from_any_directory(clone_run):
    # the paper's uncompensated errors (Table 1: 1.184, 2.115, 1.44e4), the URDF found
    # through the config's ../urdf/ path
    m = clone_run["cases"]["without_nn"]
    assert 0.3 < m["sse_pos"] < 5 and 3e3 < m["sse_fe"] < 1e5
    assert f"urdf: {ROOT / 'urdf' / 'puma560_2dof.urdf'}" in clone_run["resolved"]


# --- the wheel ----------------------------------------------------------------------------

def test_pyproject_lists_every_package_of_the_source_tree():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    on_disk = {init.parent.relative_to(ROOT).as_posix().replace("/", ".")
               for init in (ROOT / "hybrid_impedance").rglob("__init__.py")}
    assert on_disk - listed == set(), "add these to [tool.setuptools] packages"
    data = {"hybrid_impedance._data.configs": "configs", "hybrid_impedance._data.urdf": "urdf"}
    assert listed - on_disk == set(data)
    assert PYPROJECT["tool"]["setuptools"]["package-dir"] == data


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel built by pip from a copy of the sources (the repository stays clean)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for d in ("hybrid_impedance", "configs", "urdf"):
        shutil.copytree(ROOT / d, src / d, ignore=ignore)
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / f, src / f)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(tmp / "dist"), str(src)], check=True)
    (whl,) = (tmp / "dist").glob("hybrid_impedance-*.whl")
    return whl


def test_wheel_holds_the_package_configs_and_urdf_and_nothing_else(wheel):
    assert check_wheel.problems(wheel) == []
    # the check itself catches a wheel that lacks a config or carries tests
    broken = wheel.with_name("broken.whl")
    with zipfile.ZipFile(wheel) as z, zipfile.ZipFile(broken, "w") as out:
        for item in z.infolist():
            if not item.filename.endswith("_data/configs/paper.yaml"):
                out.writestr(item, z.read(item))
        out.writestr("tests/test_cli.py", "")
    assert check_wheel.problems(broken) == [
        "missing: hybrid_impedance/_data/configs/paper.yaml",
        "unexpected top-level entry: tests/test_cli.py"]


def test_installed_wheel_runs_a_shipped_config_by_name(wheel, tmp_path, clone_run):
    """The wheel's files alone (its dependencies are this environment's), from elsewhere."""
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True)
    env = dict(os.environ, PYTHONPATH=str(target))
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()

    def hic_run(*args):
        return subprocess.run([sys.executable, "-m", "hybrid_impedance.cli", *args], cwd=cwd,
                              env=env, capture_output=True, text=True)

    listed = hic_run("--list")
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.splitlines()[-1] == \
        f"(files in {target / 'hybrid_impedance' / '_data' / 'configs'})"
    assert [r.split()[0] for r in listed.stdout.splitlines()[:-2]] == RUN_CONFIGS
    ran = hic_run("paper", "--case", "without_nn", "--no-figures")
    assert ran.returncode == 0, ran.stderr
    resolved = (cwd / "runs" / "paper" / "config.resolved.yaml").read_text()
    assert f"urdf: {target / 'hybrid_impedance' / '_data' / 'urdf' / 'puma560_2dof.urdf'}" \
        in resolved
    installed = json.loads((cwd / "runs" / "paper" / "metrics.json").read_text())["cases"]
    assert installed == clone_run["cases"]  # the same numbers as the clone's
    # a shipped sweep by name finds its base config (config: paper.yaml) beside it
    swept = subprocess.run([sys.executable, "-c", "import sys; from hybrid_impedance.cli.sweep "
                            "import main; sys.exit(main(sys.argv[1:]))", "sweep_paper_checks",
                            "--dry-run"], cwd=cwd, env=env, capture_output=True, text=True)
    assert swept.returncode == 0, swept.stderr
    assert swept.stdout.endswith("4 point(s) × 2 case(s) (without_nn, with_nn) = 8 run(s)\n")
