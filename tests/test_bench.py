"""Smoke test of benchmarks/bench.py: it runs and writes its figures (no timing asserted)."""

import json
import math
import subprocess
import sys

from .conftest import ROOT


def test_bench_quick_writes_the_json_keys(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench.py"), "--quick",
                           "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "controller step" in proc.stdout and "paper experiment" in proc.stdout
    data = json.loads(out.read_text())
    assert set(data["paper_realtime_factor"]) == {"without_nn", "with_nn"}
    assert set(data["controller_step_us"]) == {"paper_2dof", "panda"}
    assert set(data["floor_ratio"]) == {"without_nn", "with_nn"}
    values = list(data["paper_realtime_factor"].values()) + list(data["floor_ratio"].values())
    for arm in data["controller_step_us"].values():
        values += [arm["median"], arm["p99"]]
        assert arm["p99"] >= arm["median"]
    assert all(math.isfinite(v) and v > 0 for v in values)
    assert all(c["completed"] for c in data["paper_cases"].values())
