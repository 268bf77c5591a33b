"""The release: one version everywhere, and the command lines' --version."""

import ast
import sys

import pytest

import hybrid_impedance
from hybrid_impedance.cli import init as cli_init
from hybrid_impedance.cli import run as cli_run
from hybrid_impedance.cli import sweep as cli_sweep

from .conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - the test extra installs tomli there
    import tomli as tomllib

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


@pytest.mark.parametrize("cli", [cli_run, cli_sweep, cli_init], ids=["hic-run", "hic-sweep",
                                                                     "hic-init"])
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
    assert attr == "hybrid_impedance.__version__"
    # ... statically (a literal assignment, so building does not import the package) ...
    tree = ast.parse((ROOT / "hybrid_impedance" / "__init__.py").read_text())
    values = [node.value.value for node in tree.body if isinstance(node, ast.Assign)
              and [getattr(t, "id", None) for t in node.targets] == ["__version__"]
              and isinstance(node.value, ast.Constant)]
    assert values == [hybrid_impedance.__version__]
    # ... which is a release version with its own CHANGELOG section.
    major, minor, patch = (int(x) for x in hybrid_impedance.__version__.split("."))
    assert (major, minor, patch) >= (0, 2, 0)
    assert f"## [{hybrid_impedance.__version__}]" in (ROOT / "CHANGELOG.md").read_text()
