"""The benchmark's shortcuts change no number: a point run in a busy worker equals its cases alone.

``hic-bench`` shares work inside a point (one built case per uncompensated run, one fair
rehearsal for every compensator that rehearses) and across the points a worker runs
(the arms' models, the compiled kernels). None of it may move a result: every row's
metrics must be bit for bit those of building and running that case alone, in a fresh
cache. And the stacked pseudo-inverse of the posture metrics must be the per-sample one.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybrid_impedance.experiment.run import run_case
from hybrid_impedance.schema.config import parse_config
from hybrid_impedance.studies.bench.grid import build_grid
from hybrid_impedance.studies.bench.runner import DETERMINISTIC_EXCLUDE, run_bench_point

from .conftest import ROOT, short_case

#: The result columns a row shares with a lone run (timings and bookkeeping left out).
_SKIP = set(DETERMINISTIC_EXCLUDE) | {"point", "case", "trace", "baseline_samples"}


def _alone(payload: dict) -> dict[str, dict]:
    """Each case of a point built and run by itself, a fresh cache each: case → metrics."""
    cfg = parse_config(payload["config"], payload["base_dir"], name=payload["name"])
    out = {}
    for name in payload["cases"]:
        run = run_case(cfg.cases[name], cache={})
        fault = run.result.fault
        out[name] = {"status": "ok" if fault is None else "fault", **run.metrics}
    return out


def _row_metrics(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in _SKIP
            and k not in ("error_type", "error")}


@pytest.mark.parametrize("arm, scenario, rehearsal", [
    ("paper", "payload", "fair"), ("ur5_wall", "sensing", "fair"),
    ("panda_wall", "delay", "fair"), ("paper", "paper", "paper")])
def test_a_point_in_a_busy_worker_equals_its_cases_run_alone(arm, scenario, rehearsal):
    """Every compensator of the point, after another point of the same arm ran in the process."""
    grid = build_grid([arm], [scenario], seeds=2, duration=0.25, validate=False,
                      rehearsal=rehearsal)
    first, point = grid.payload(grid.points[0]), grid.payload(grid.points[-1])
    run_bench_point(first)  # the worker has warmed up and run another point of this arm
    rows = {r["case"]: r for r in run_bench_point(point)}
    alone = _alone(point)
    assert set(rows) == set(alone) == set(grid.compensators)
    for name, ref in alone.items():
        got = _row_metrics(rows[name])
        # bit for bit: the same JSON (NaN, None and every float's last bit included)
        assert json.dumps(got, sort_keys=True) == json.dumps(ref, sort_keys=True), name


def test_the_fair_rehearsal_is_shared_and_is_not_the_scored_run():
    """nn and identified rehearse on one run that differs from the scored point's own."""
    grid = build_grid(["paper"], ["paper"], ["none", "nn", "identified"], seeds=1,
                      duration=0.25, validate=False)
    assert grid.rehearsal == "fair" and grid.description()["rehearsal"] == "fair"
    payload = grid.payload(grid.points[0])
    cfg = parse_config(payload["config"], payload["base_dir"], name=payload["name"])
    cache: dict = {}
    for name in payload["cases"]:
        run_case(cfg.cases[name], cache=cache)
    runs = [k for k in cache if isinstance(k, str)]
    assert len(runs) == 2  # the scored point's uncompensated run and one rehearsal
    scored, rehearsal = (cache[k] for k in runs)
    assert not np.array_equal(scored.f_d, rehearsal.f_d)
    paper = build_grid(["paper"], ["paper"], ["none", "nn"], seeds=1, duration=0.25,
                       validate=False, rehearsal="paper")
    assert paper.hash() != grid.hash() and paper.description()["rehearsal"] == "paper"


def test_the_stacked_posture_pseudo_inverse_is_the_per_sample_one():
    """posture_metrics' one stacked pinv gives the per-sample formula's numbers exactly."""
    from hybrid_impedance.simulation.metrics import posture_metrics

    run = run_case(short_case(ROOT / "configs" / "panda_wall.yaml", "without_nn", 0.3))
    sc, r = run.built, run.result
    posture = sc.nullspace.q_posture if sc.nullspace is not None else sc.q0
    err = r.q - sc.robot.angles(sc.robot.configuration(np.asarray(posture, float)))
    e_null = np.empty(len(r))
    for k in range(len(r)):
        J_t = sc.task.project(sc.robot.tool_jacobian(sc.robot.configuration(r.q[k])))
        e_null[k] = np.linalg.norm(err[k] - np.linalg.pinv(J_t) @ (J_t @ err[k]))
    got = posture_metrics(r, sc.robot, sc.task, posture)
    assert got["max_nullspace_posture_error"] == float(np.max(e_null))
    assert got["final_nullspace_posture_error"] == float(e_null[-1])
    assert run.metrics["max_nullspace_posture_error"] == float(np.max(e_null))
