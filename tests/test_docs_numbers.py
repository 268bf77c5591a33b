"""Every number in the docs is the current code's: ``docs/regenerate.py --check --fast``.

The fast subset reruns the deterministic physics tables (Table 1 of the paper
config, the Panda, both engines, the uncertainty sweep) and
fails, one line per cell, when a documented number no longer comes out. The
seeded tables (the sensing sweep, the UR5), the slower ones (the stability
map, the starters, the long noisy run) and the timing tables are left to
``python docs/regenerate.py --check`` (see its docstring).
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "regenerate.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)


def test_every_fast_table_in_the_docs_comes_out_of_the_current_code():
    proc = _run("--check", "--fast")
    assert proc.returncode == 0, (f"documented numbers that no longer come out:\n{proc.stdout}"
                                  f"\n{proc.stderr[-3000:]}")
    assert "0 difference(s)" in proc.stderr


def test_check_names_the_page_table_and_cell_of_a_number_that_moved(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    page = (ROOT / "docs" / "reproduction.md").read_text()
    assert "| SSE(y) | 1.121 |" in page      # the regenerated Table 1 row
    shutil.copy(ROOT / "docs" / "reproduction.md", docs / "reproduction.md")
    (docs / "reproduction.md").write_text(page.replace("| SSE(y) | 1.121 |", "| SSE(y) | 1.122 |"))
    proc = _run("--check", "--only", "reproduction-table1", "--docs", str(docs))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert proc.stdout.splitlines() == [
        "docs/reproduction.md: reproduction-table1: row 'SSE(y)', column 'without NN (this)': "
        "page '1.122', now '1.121'"]


def test_list_names_every_table_with_its_page():
    proc = _run("--list")
    assert proc.returncode == 0, proc.stderr
    names = [line.split()[0] for line in proc.stdout.splitlines()]
    assert {"reproduction-table1", "beyond-sensing", "arms-ur5", "stability-map"} <= set(names)
    for line in proc.stdout.splitlines():
        name, page = line.split()[:2]
        assert f"<!-- regen:{name} -->" in (ROOT / page).read_text(), line
