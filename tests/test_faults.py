"""Faults during a run: every cycle is checked, a violation stops cleanly and keeps
what was computed (exit code 3), torque limits saturate and are counted."""

import json

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main
from hybrid_impedance.control import compensators
from hybrid_impedance.control.compensators import (
    CompensatorOutput,
    NoCompensator,
    TargetCompensator,
)
from hybrid_impedance.experiment.run import build_case, run_case
from hybrid_impedance.schema.config import parse_config
from hybrid_impedance.simulation.limits import JointLimits
from hybrid_impedance.simulation.metrics import compute_metrics

from .conftest import PAPER, PUMA


def paper(**sections) -> dict:
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    for key, value in sections.items():
        node = cfg
        *head, last = key.split("__")
        for k in head:
            node = node.setdefault(k, {})
        node[last] = value
    return cfg


def case(cfg: dict, name: str = "without_nn"):
    return parse_config(cfg, PAPER.parent).cases[name]


@pytest.fixture(scope="module")
def clean():
    """The paper's uncompensated run, unchanged."""
    return build_case(case(paper())).run(NoCompensator(2))


class NaNAfter(TargetCompensator):
    """Φ = 0 (like NoCompensator) for k samples, then NaN: an injected fault (Python)."""

    def __init__(self, m, k):
        self.m, self._zero = m, np.zeros(m)
        self.k, self.calls = k, 0

    def output(self, x_t):
        self.calls += 1
        return self._zero if self.calls <= self.k else np.full(self.m, np.nan)


def strict_json(text):
    def refuse(c):
        raise ValueError(f"non-strict JSON constant {c}")
    return json.loads(text, parse_constant=refuse)


# -- the NaN stop ------------------------------------------------------------

def test_injected_nan_stops_at_that_sample_and_keeps_the_rows_before(clean):
    K = 1234
    r = build_case(case(paper())).run(NaNAfter(2, K))
    assert not r.completed and r.fault.kind == "non_finite"
    assert r.fault.time == pytest.approx(K * 1e-3) and "non-finite torque" in str(r.fault)
    assert len(r) == K
    # the rows before the fault are exactly those of the clean run
    for name in ("q", "dq", "tau", "f_e", "e", "x_t"):
        np.testing.assert_array_equal(getattr(r, name), getattr(clean, name)[:K])
    last = r.events[-1]
    assert (last.t, last.kind) == (r.fault.time, "non_finite")
    assert len(last.values["q"]) == 2 and np.all(np.isnan(last.values["tau_command"]))
    m = compute_metrics(r)
    assert m["completed"] is False and m["samples"] == K
    assert m["fault"]["kind"] == "non_finite" and m["fault"]["t"] == r.fault.time


def test_cli_writes_the_samples_before_a_fault_and_exits_3(tmp_path, capsys, monkeypatch):
    K = 500
    real = NoCompensator.__init__

    def init(self, m):
        real(self, m)
        self.calls = 0

    def step(self, inp):  # the Python path (no compiled form): NaN after K samples
        self.calls += 1
        return CompensatorOutput(phi=None if self.calls <= K else np.full(self.m, np.nan))

    monkeypatch.setattr(compensators.NoCompensator, "__init__", init)
    monkeypatch.setattr(compensators.NoCompensator, "step", step)
    monkeypatch.setattr(compensators.NoCompensator, "compiled", lambda self, ctx: None)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(paper()))
    out = tmp_path / "run"
    code = main([str(cfg), "--out", str(out), "--case", "without_nn"])
    err = capsys.readouterr().err
    assert code == 3
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "case without_nn stopped at t = 0.5000 s: non_finite" in err
    assert not (out / "PARTIAL").exists() and not out.with_name("run.partial").exists()
    m = strict_json((out / "metrics.json").read_text())["cases"]["without_nn"]
    assert m["completed"] is False and m["samples"] == K and m["fault"]["kind"] == "non_finite"
    rows = np.loadtxt(out / "without_nn.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == K and np.all(np.isfinite(rows[:, 1:5]))
    events = strict_json((out / "without_nn_events.json").read_text())
    assert events[-1]["kind"] == "non_finite" and events[-1]["t"] == pytest.approx(0.5)
    assert set(events[-1]["values"]) >= {"q", "dq", "tau_command"}
    assert (out / "figures" / "without_nn_positions.png").is_file()


def test_unstable_gains_stop_with_the_first_bound_crossed():
    # Kd = 1e7 with Md = 2.5: ω = 2000 rad/s, twice the 1 kHz control rate, so the
    # sampled loop is unstable. Each check, when the ones before it are turned off,
    # catches the divergence; with all of them off only the NaN remains.
    base = dict(task__Kd=[250.0, 1e7])
    runs = {}
    for label, limits in [
        ("torque_divergence", {}),
        ("velocity_limit", {"torque_divergence_factor": None}),
        ("position_limit", {"torque_divergence_factor": None, "velocity_factor": None}),
        ("non_finite", {"torque_divergence_factor": None, "velocity_factor": None,
                        "position_margin": None}),
    ]:
        r = run_case(case(paper(**base, simulation__limits=limits))).result
        assert not r.completed and r.fault.kind == label, (label, str(r.fault))
        runs[label] = r
    # each check that is turned off lets the run go on a little longer
    times = [runs[k].fault.time for k in ("torque_divergence", "velocity_limit",
                                          "position_limit", "non_finite")]
    assert times == sorted(times) and times[0] < times[-1] < 0.05
    v = runs["velocity_limit"].fault.values
    assert abs(v["value"]) > v["bound"] == 4.0 and v["joint"] in ("joint1", "joint2")
    assert "beyond its bound 4 rad/s (1 × URDF velocity limit)" in str(runs["velocity_limit"]
                                                                       .fault)


def test_position_limit_from_the_urdf(tmp_path, clean):
    # The reference keeps q1 ≤ 0 (link 1 horizontal at the end); the uncompensated
    # arm overshoots to q1 ≈ 0.05 rad. A URDF limit at 0.03 rad passes the path check
    # but stops the run where the arm crosses it.
    assert clean.q[:, 0].max() > 0.04
    arm = tmp_path / "arm.urdf"
    arm.write_text(PUMA.read_text().replace('lower="-3.1416" upper="3.1416" effort="200"',
                                            'lower="-3.1416" upper="0.03" effort="200"'))
    r = run_case(case(paper(robot__urdf=str(arm)))).result
    assert r.fault.kind == "position_limit" and r.fault.values["joint"] == "joint1"
    k = len(r)
    assert np.all(r.q[:, 0] <= 0.03) and clean.q[k, 0] > 0.03 >= clean.q[k - 1, 0]
    np.testing.assert_array_equal(r.q, clean.q[:k])
    # with a margin of 0.05 rad the same arm completes
    r = run_case(case(paper(robot__urdf=str(arm),
                            simulation__limits={"position_margin": 0.05}))).result
    assert r.completed


def test_fault_on_the_first_sample_leaves_a_valid_empty_log(tmp_path, capsys):
    # a divergence bound below gravity's torque: the very first command crosses it
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(paper(simulation__limits={"torque_divergence_factor": 1e-3})))
    out = tmp_path / "run"
    assert main([str(cfg), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "torque_divergence" in err and err.count("\n") == 1
    meta = strict_json((out / "metrics.json").read_text())
    for name in ("without_nn", "with_nn"):
        m = meta["cases"][name]
        assert m["samples"] == 0 and m["completed"] is False and m["fault"]["t"] == 0.0
        assert (out / f"{name}.csv").read_text().startswith("t,q_1")
    assert (out / "figures" / "sse_summary.png").is_file()


class SingularAfter(TargetCompensator):
    """Φ = 0 for 10 samples, then a LinAlgError inside the control step (Python)."""

    def __init__(self, m):
        self.m, self._zero = m, np.zeros(m)
        self.calls = 0

    def output(self, x_t):
        self.calls += 1
        if self.calls > 10:
            raise np.linalg.LinAlgError("Singular matrix")
        return self._zero


def test_singular_linear_algebra_is_a_numerical_failure():
    r = build_case(case(paper())).run(SingularAfter(2))
    assert r.fault.kind == "numerical_failure" and len(r) == 10
    assert "Singular matrix" in str(r.fault) and r.events[-1].kind == "numerical_failure"


# -- torque limits -------------------------------------------------------------

LIMIT = [70.0, 100.0]  # joint 1 needs up to ≈ 86 N·m in the paper's run; joint 2 < 20 N·m


@pytest.fixture(scope="module")
def saturated():
    cfg = paper(simulation__torque_limit="saturate", simulation__limits={"torque": LIMIT})
    return run_case(case(cfg))


def test_saturation_clips_to_the_limit_and_is_counted(saturated, clean):
    r, m = saturated.result, saturated.metrics
    assert r.completed
    lim = np.array(LIMIT)
    assert np.all(np.abs(r.tau) <= lim)
    np.testing.assert_array_equal(r.tau, np.clip(r.tau_cmd, -lim, lim))
    clipped = r.tau != r.tau_cmd
    assert m["torque_saturated_samples"] == int(clipped.any(axis=1).sum()) > 100
    assert m["torque_saturated_per_joint"] == [int(clipped[:, 0].sum()), 0]
    assert m["torque_saturated_fraction"] == pytest.approx(m["torque_saturated_samples"] / 3000)
    # one event per saturation episode: starts where the clipping starts
    starts = np.flatnonzero(np.diff(np.r_[False, clipped.any(axis=1)].astype(int)) == 1)
    ev = [e for e in r.events if e.kind == "torque_saturated"]
    assert [e.t for e in ev] == pytest.approx(r.t[starts].tolist())
    assert ev[0].values["joints"] == ["joint1"] and ev[0].values["limit"] == LIMIT
    assert m["event_counts"]["torque_saturated"] == len(ev)
    # the clean run never differs between command and applied torque
    assert compute_metrics(clean)["torque_saturated_samples"] == 0
    np.testing.assert_array_equal(clean.tau, clean.tau_cmd)


def test_stop_mode_stops_where_saturation_would_start(saturated):
    cfg = paper(simulation__torque_limit="stop", simulation__limits={"torque": LIMIT})
    r = run_case(case(cfg)).result
    first = np.flatnonzero((saturated.result.tau != saturated.result.tau_cmd).any(axis=1))[0]
    assert r.fault.kind == "torque_limit" and len(r) == first
    assert r.fault.time == pytest.approx(saturated.result.t[first])
    assert "joint 'joint1' torque command" in str(r.fault) and "exceeds its limit 70 N·m" \
        in str(r.fault)
    np.testing.assert_array_equal(r.tau, saturated.result.tau[:first])


def test_saturate_at_the_urdf_efforts_needs_them(tmp_path):
    arm = tmp_path / "arm.urdf"
    arm.write_text(PUMA.read_text().replace('effort="100"', 'effort="0"'))
    from hybrid_impedance.errors import ConfigError

    with pytest.raises(ConfigError, match="URDF gives no effort for joint2"):
        build_case(case(paper(robot__urdf=str(arm), simulation__torque_limit="saturate")))
    # the paper's limits (200, 100 N·m) never bind
    r = run_case(case(paper(simulation__torque_limit="saturate")))
    assert r.metrics["torque_saturated_samples"] == 0 and r.result.completed


# -- the checks themselves -------------------------------------------------------

@pytest.fixture()
def limits(puma):
    return JointLimits.from_robot(puma, torque_mode="saturate")


@pytest.mark.parametrize("q,dq,s,kind", [
    ([np.nan, 0.0], [0.0, 0.0], [0.0], "non_finite"),
    ([0.0, np.inf], [0.0, 0.0], [0.0], "non_finite"),
    ([0.0, 0.0], [-np.inf, 0.0], [0.0], "non_finite"),
    ([0.0, 0.0], [0.0, 0.0], [np.nan], "non_finite"),
    ([3.2, 0.0], [0.0, 0.0], [0.0], "position_limit"),
    ([0.0, -3.2], [0.0, 0.0], [0.0], "position_limit"),
    ([0.0, 0.0], [0.0, -4.01], [0.0], "velocity_limit"),
    ([3.1416, -3.1416], [4.0, -4.0], [1e300], None),  # exactly on the bounds is allowed
])
def test_state_check(limits, q, dq, s, kind):
    f = limits.check_state(0.5, np.array(q), np.array(dq), np.array(s))
    assert (f is None) if kind is None else (f.kind == kind and f.time == 0.5)


@pytest.mark.parametrize("tau,kind,applied", [
    ([199.0, -99.0], None, [199.0, -99.0]),
    ([250.0, -150.0], None, [200.0, -100.0]),
    ([2000.0, 0.0], None, [200.0, 0.0]),
    ([2000.1, 0.0], "torque_divergence", None),
    ([0.0, np.nan], "non_finite", None),
    ([-np.inf, 0.0], "non_finite", None),
])
def test_torque_check(limits, tau, kind, applied):
    out, sat, f = limits.command(0.1, np.array(tau))
    if kind is None:
        assert f is None and out.tolist() == applied and sat == (applied != tau)
    else:
        assert f.kind == kind and f.values["tau_command"][0] == tau[0]


def test_unbounded_limits_catch_only_non_finite():
    lim = JointLimits.unbounded(2)
    big = np.array([1e300, -1e300])
    assert lim.check_state(0, big, big, np.zeros(1)) is None
    assert lim.command(0, big)[2] is None
    assert lim.check_state(0, np.array([np.inf, 0.0]), big, np.zeros(1)).kind == "non_finite"
    assert lim.command(0, np.array([0.0, -np.inf]))[2].kind == "non_finite"


def test_metrics_are_strict_json_after_a_fault(tmp_path):
    from hybrid_impedance.experiment.run_folder import write_metrics

    r = build_case(case(paper())).run(NaNAfter(2, 3))
    m = compute_metrics(r)
    write_metrics(tmp_path / "m.json", {"c": m}, {"note": float("nan")})
    back = strict_json((tmp_path / "m.json").read_text())
    assert back["note"] is None and back["cases"]["c"]["samples"] == 3

