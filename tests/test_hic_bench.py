"""hic-bench: the grid, its validation, the resumable journal, the leaderboard, the cost column.

The acceptance test runs ``--quick`` over every (compensator, scenario, arm) cell the
registries hold and accepts only ``ok`` or a fault listed in studies/bench/expected.py.
"""

import json
from typing import ClassVar, Literal

import numpy as np
import pytest

from hybrid_impedance.cli import bench as cli_bench
from hybrid_impedance.registry import COMPENSATORS, SCENARIOS, Entry
from hybrid_impedance.studies.bench.expected import expected_reason
from hybrid_impedance.studies.bench.grid import (
    DEFAULT_ARMS,
    MAX_SEEDS,
    build_grid,
    draw_model_error,
    load_gains,
    perturbation,
    seed_streams,
)
from hybrid_impedance.studies.bench.leaderboard import group_stats, leaderboard_markdown
from hybrid_impedance.studies.bench.runner import DETERMINISTIC_EXCLUDE, finish_rows, run_bench
from hybrid_impedance.studies.bench.scenarios import ScenarioSpec, Variant
from hybrid_impedance.studies.bench.statistics import holm, ratio_ci

from .conftest import ROOT


def _one_line_exit_2(capsys, argv, *needles):
    assert cli_bench.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hic-bench: error: "), err
    for n in needles:
        assert n in err, err
    return err


# --------------------------------------------------------------------------- the grid


def test_grid_size_and_cases():
    g = build_grid(["paper"], ["paper"], ["none", "nn", "time_delay"], 3)
    assert len(g.points) == 3 and g.runs == 9
    assert [p.seed for p in g.points] == [0, 1, 2]
    cfg = g.points[1].config
    assert cfg["seed"] == seed_streams(1).network  # the network's own stream
    assert cfg["sensors"]["seed"] == seed_streams(1).sensors
    assert g.points[0].config["seed"] == 0 and "sensors" not in g.points[0].config
    assert set(cfg["cases"]) == {"none", "nn", "time_delay"}
    assert cfg["cases"]["nn"]["compensator"] == load_gains()["nn"]
    assert "seed" not in cfg["cases"]["nn"]["compensator"]["init"]  # the case's seed is used
    full = build_grid(validate=False)  # every scenario has at least one variant
    assert {p.arm for p in full.points} == set(DEFAULT_ARMS)
    assert full.compensators == list(COMPENSATORS.names())
    assert len(full.points) >= len(SCENARIOS.names()) * len(DEFAULT_ARMS) * 5
    assert len({p.key for p in full.points}) == len(full.points)


def test_seed_zero_is_the_papers_and_later_seeds_draw_within_the_error():
    assert perturbation(0, 6) == {"mass_scale": 1.2, "com_scale": 1.2, "inertia_scale": 1.2}
    assert draw_model_error(0, 6).friction is None and draw_model_error(0, 6).wall == 1.0
    drawn = []
    for s in range(1, 21):
        me = draw_model_error(s, 6, 0.2)
        again = draw_model_error(s, 6, 0.2)  # deterministic
        assert me.estimate == again.estimate and np.array_equal(me.friction, again.friction)
        for term in ("mass_scale", "com_scale", "inertia_scale"):
            assert len(me.estimate[term]) == 6
            drawn += me.estimate[term]
        drawn += list(me.friction.ravel()) + [me.wall, me.mu]
    drawn = np.array(drawn)
    assert drawn.min() >= 0.8 and drawn.max() <= 1.2
    assert len(np.unique(drawn)) == len(drawn)  # continuous, not a sign flip
    # uniform on [0.8, 1.2]: mean 1, variance 0.4² / 12 (n = 20 × 28 draws)
    assert abs(drawn.mean() - 1.0) < 4 * np.sqrt(0.4 ** 2 / 12 / len(drawn))
    # the draw is the model stream's, in the documented order
    rng = np.random.default_rng(np.random.SeedSequence(3).spawn(3)[0])
    body = rng.uniform(0.8, 1.2, size=(3, 6))
    assert draw_model_error(3, 6).estimate["inertia_scale"] == list(body[2])
    assert np.array_equal(draw_model_error(3, 6).friction, rng.uniform(0.8, 1.2, size=(2, 6)))


def test_the_three_streams_are_separate():
    """Model error, sensor noise and the network's weights draw from spawned children."""
    for s in (1, 2, 7):
        st = seed_streams(s)
        kids = np.random.SeedSequence(s).spawn(3)
        assert st.sensors == int(kids[1].generate_state(1)[0])
        assert st.network == int(kids[2].generate_state(1)[0])
        assert len({st.sensors, st.network, s}) == 3
    # the error's size changes the model's factors, never the noise's or the network's seed
    g1 = build_grid(["paper"], ["paper"], ["none"], 3, error=0.1, validate=False)
    g2 = build_grid(["paper"], ["paper"], ["none"], 3, error=0.2, validate=False)
    for a, b in zip(g1.points, g2.points, strict=True):
        assert a.config["seed"] == b.config["seed"]
        assert a.config.get("sensors") == b.config.get("sensors")
    assert g1.points[1].config["estimate"] != g2.points[1].config["estimate"]


def test_plant_friction_and_wall_are_scaled_by_the_drawn_factors():
    g = build_grid(["paper"], ["paper", "stiffness"], ["none"], 2, validate=True)
    base = g.arms[0].data
    for p in g.points:
        me = draw_model_error(p.seed, 2)
        fr = p.config["robot"]["friction"]
        if p.seed == 0:
            assert fr == base["robot"]["friction"]
            continue
        nominal = base["robot"]["friction"]
        assert fr["viscous"] == pytest.approx(np.array(nominal["viscous"]) * me.friction[0])
        assert fr["coulomb"] == pytest.approx(np.array(nominal["coulomb"]) * me.friction[1])
        k = p.values.get("stiffness", base["wall"]["Ke1"])
        assert p.config["wall"]["Ke1"] == pytest.approx(k * me.wall)
        # a Mills-Lockhorst wall's state must be resolved by the step: h <= Be / Ke2
        sim = p.config["simulation"]
        h = sim.get("integration_step") or sim["control_period"]
        assert h <= p.config["wall"]["Be"] / p.config["wall"]["Ke2"] * (1 + 1e-9)


def test_benchmark_seeds_never_reach_the_tuning_seeds(capsys):
    _one_line_exit_2(capsys, ["--seeds", str(MAX_SEEDS + 1), "--dry-run"], "--seeds",
                     str(MAX_SEEDS))
    g = build_grid(["paper"], ["paper"], ["none"], 2, first_seed=MAX_SEEDS, validate=False)
    assert [p.seed for p in g.points] == [MAX_SEEDS, MAX_SEEDS + 1]


def test_quick_grid_is_one_seed_short_runs():
    g = build_grid(["paper"], quick=True, validate=False)
    assert {p.seed for p in g.points} == {0}
    assert all(p.config["simulation"]["duration"] == 1.0 for p in g.points)


# --------------------------------------------------------------------------- bad input


def test_bad_names_are_one_line_exit_2(capsys):
    _one_line_exit_2(capsys, ["--compensators", "nope", "--dry-run"], "unknown compensator",
                     "time_delay")
    _one_line_exit_2(capsys, ["--scenarios", "nope", "--dry-run"], "unknown scenario", "paper")
    _one_line_exit_2(capsys, ["--arms", "nope", "--dry-run"], "ur5_wall", "paper")
    _one_line_exit_2(capsys, ["--arms", "fr3_wall", "--dry-run"], "not a simulator")
    _one_line_exit_2(capsys, ["--seeds", "0", "--dry-run"], "--seeds")
    _one_line_exit_2(capsys, ["--workers", "0", "--dry-run"], "--workers")


def test_a_point_that_does_not_validate_is_refused_before_running(capsys, tmp_path):
    class Broken(ScenarioSpec):
        name: Literal["broken_test"] = "broken_test"

    entry = SCENARIOS.register(Entry("broken_test", Broken, lambda spec, arm: [
        Variant("bad", {"wall": {"Ke1": -1.0}})]))
    try:
        _one_line_exit_2(capsys, ["--arms", "paper", "--scenarios", "broken_test", "--out",
                                  str(tmp_path / "o")], "point paper/broken_test/bad/s0",
                         "Ke1")
        assert not (tmp_path / "o").exists()
    finally:
        SCENARIOS.unregister(entry.name)


def test_a_scenario_the_engine_cannot_do_is_refused(capsys):
    class NeedsMujoco(ScenarioSpec):
        name: Literal["friction_test"] = "friction_test"
        engine: ClassVar[str | None] = "mujoco"
        summary: ClassVar[str] = "surface friction"

    entry = SCENARIOS.register(Entry("friction_test", NeedsMujoco, lambda spec, arm: [
        Variant("", {"plant": {"engine": "mujoco"}})]))
    try:
        _one_line_exit_2(capsys, ["--scenarios", "friction_test", "--engine", "pinocchio",
                                  "--dry-run"],
                         "scenario 'friction_test' needs plant.engine mujoco (surface "
                         "friction); --engine pinocchio cannot model it")
    finally:
        SCENARIOS.unregister(entry.name)


def test_dry_run_and_list(capsys):
    assert cli_bench.main(["--arms", "paper", "--seeds", "2", "--dry-run"]) == 0
    out = capsys.readouterr().out
    n = len(COMPENSATORS.names())
    from hybrid_impedance.studies.bench.grid import load_arm
    from hybrid_impedance.studies.bench.scenarios import variants

    facts = load_arm("paper").facts
    points = 2 * sum(len(variants(s, facts)) for s in SCENARIOS.names())
    # the stiffness scenario's 3 walls (1e4 N/m is the arm's own: the paper scenario's run),
    # the friction scenario's two (its mu = 0 control and mu = 0.3); delay's 3 delays,
    # actuator's 3 cut-offs, rate's 2 rates
    assert points == 2 * (len(SCENARIOS.names()) + 2 + 1 + 2 + 2 + 1)
    assert f"{points} point(s) × {n} compensator(s) ({', '.join(COMPENSATORS.names())}) " \
        f"= {points * n} run(s)" in out
    assert cli_bench.main(["--list"]) == 0
    out = capsys.readouterr().out
    for name in (*SCENARIOS.names(), *COMPENSATORS.names(), *DEFAULT_ARMS):
        assert name in out


# --------------------------------------------------------------------------- the leaderboard


def _row(comp, seed, sse, status="ok", **kw):
    return {"arm": "a", "scenario": "s", "variant": "", "values": {}, "seed": seed,
            "compensator": comp, "status": status, "sse_fe": sse, **kw}


def test_leaderboard_ranks_faults_last_and_prints_a_tie_it_cannot_separate():
    rows = [_row("none", s, v) for s, v in enumerate([10.0, 30.0, 20.0, 40.0])]
    rows += [_row("x", s, v) for s, v in enumerate([1.0, 9.0, 3.0, 5.0])]
    rows += [_row("y", s, v) for s, v in enumerate([2.0, 2.0, 100.0])]
    rows += [_row("y", 3, 0.0, "fault"), _row("z", 0, None, "error")]
    recs = group_stats(rows, ["none", "x", "y", "z"])[("a", "s", "")]
    # medians over every seed, a fault +inf: x of (1, 3, 5, 9) = 4; none 25;
    # y of (2, 2, 100, inf) = 51 (its fault is not dropped: without it y would lead with 2)
    assert [r["compensator"] for r in recs] == ["x", "none", "y", "z"]
    assert [r["score"] for r in recs[:3]] == [4.0, 25.0, 51.0] and recs[3]["score"] == np.inf
    # the ok runs' quartiles stay in the metric columns: linear (10, 20, 30, 40) -> 17.5, 32.5
    assert recs[1]["sse_fe"] == (17.5, 25.0, 32.5)
    assert recs[2]["faults"] == 1 and recs[2]["ok"] == 3 and recs[3]["errors"] == 1
    # x / none per seed: 0.1, 0.3, 0.15, 0.125 -> median 0.1375
    assert recs[0]["vs_none"].median == pytest.approx(0.1375)
    # four seeds: the exact two-sided signed-rank p of x against none is 2/2^4 = 0.125,
    # so nothing is separated and the cell is a tie
    v = recs[0]["verdict"]
    assert not v.separated and v.tied[:2] == ["x", "none"]
    md = leaderboard_markdown(rows, ["none", "x", "y", "z"])
    assert "| 1 | x | 4/4 | 0 | 0 | 0.138 [" in md
    assert "| 3 | y | 3/4 | 1 | 0 |" in md and "| — | z | 0/1 | 0 | 1 |" in md
    assert "| best | tie: x, none, y, z | |" in md


def test_best_only_where_the_holm_corrected_signed_rank_test_separates():
    n = 20
    rows = []
    for s in range(n):
        # distinct paired differences (no ties: the exact null distribution applies)
        b = 2.0 + 0.03 * s
        rows += [_row("none", s, 100.0 + s), _row("a", s, 1.0 + 0.01 * s), _row("b", s, b),
                 _row("c", s, b + (-1) ** s * 0.5 * (1 + 0.01 * s))]
    recs = group_stats(rows, ["none", "a", "b", "c"])[("a", "s", "")]
    v = recs[0]["verdict"]
    # a < b, c, none at every seed: exact two-sided p = 2 / 2^20 each; Holm over the 3
    # comparisons multiplies the smallest by 3, the next by 2, the last by 1 (then the
    # running maximum): 6 / 2^20 for all three
    assert v.winner == "a" and v.separated and v.tied == ["a"]
    assert v.p_holm["b"] == pytest.approx(6 / 2 ** n)
    assert v.p_holm["none"] == pytest.approx(6 / 2 ** n)
    md = leaderboard_markdown(rows, ["none", "a", "b", "c"])
    assert "| best | a | |" in md and "| a | 0.0" in md
    # b and c are not separable: c − b alternates in sign with growing size, so the signed
    # ranks split 100 / 110
    sub = [r for r in rows if r["compensator"] in ("b", "c")]
    v2 = group_stats(sub, ["b", "c"])[("a", "s", "")][0]["verdict"]
    assert not v2.separated and set(v2.tied) == {"b", "c"}
    # a faulted seed is the largest difference: one fault of a against b keeps a ahead
    # (median) but costs significance only by that one rank
    flip = [dict(r, status="fault") if r["compensator"] == "a" and r["seed"] == 0 else r
            for r in rows if r["compensator"] in ("a", "b")]
    v3 = group_stats(flip, ["a", "b"])[("a", "s", "")][0]["verdict"]
    # signed ranks: the fault +20, the other 19 seeds -1..-19; P(W+ <= 20) = 371 / 2^20
    assert v3.winner == "a" and v3.separated
    assert v3.p_holm["b"] == pytest.approx(2 * 371 / 2 ** 20)


def test_holm_and_the_bootstrap_interval():
    # Holm by hand: p (0.01, 0.04, 0.03) -> sorted 0.01·3 = 0.03, 0.03·2 = 0.06, 0.04·1 ->
    # max(0.06, 0.04) = 0.06
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0])
    r = ratio_ci(x, np.full_like(x, 2.0))
    assert r.median == 3.0 and r.n == 11
    # a percentile interval of the median lies between sample order statistics
    assert 1.0 <= r.low <= 3.0 <= r.high <= 5.5
    assert ratio_ci(x, np.full_like(x, 2.0)) == r  # seeded: reproducible
    same = ratio_ci(np.full(5, 3.0), np.full(5, 1.5))
    assert (same.low, same.median, same.high) == (2.0, 2.0, 2.0)
    # the reference's faulted seeds leave the sample; the compensator's are +inf in it
    ref = np.array([1.0, np.inf, 1.0, 1.0])
    r = ratio_ci(np.array([0.5, 0.5, np.inf, 0.5]), ref)
    assert r.n == 3 and r.median == 0.5 and r.high == np.inf
    assert ratio_ci(x[:2], np.array([np.inf, np.inf])) is None


def test_cost_column():
    from hybrid_impedance.studies.bench.grid import Point

    p = Point(0, "a", "s", "", {}, 0, {}, ".", 1.0)
    rows = [{"point": 0, "case": "none", "status": "ok", "samples": 1000, "loop_s": 0.5,
             "baseline_loop_s": 0.5, "baseline_samples": 1000, "trace": None},
            {"point": 0, "case": "x", "status": "ok", "samples": 1000, "loop_s": 0.8,
             "baseline_loop_s": 0.5, "baseline_samples": 1000, "trace": None},
            {"point": 0, "case": "y", "status": "fault", "samples": 500, "loop_s": 0.3,
             "baseline_loop_s": 0.5, "baseline_samples": 1000, "trace": None}]
    out = {r["compensator"]: r for r in finish_rows(p, rows)}
    assert out["none"]["cost_us"] == 0.0 and out["none"]["loop_us"] == 500.0
    assert out["x"]["cost_us"] == pytest.approx((0.8 - 0.5) / 1000 * 1e6)
    assert out["y"]["cost_us"] == pytest.approx(0.3 / 500 * 1e6 - 500.0)  # per sample
    assert "trace" not in out["x"] and out["x"]["arm"] == "a"


def test_no_repeated_column_and_a_mu_zero_control():
    from hybrid_impedance.studies.bench.grid import load_arm
    from hybrid_impedance.studies.bench.scenarios import variants

    for arm in DEFAULT_ARMS:
        facts = load_arm(arm).facts
        own = facts.case.wall.Ke1
        ks = [v.values["stiffness"] for v in variants("stiffness", facts)]
        assert own not in ks and ks == [k for k in (1e3, 1e5, 1e6) if k != own]
        control, fric = variants("friction", facts)
        assert (control.label, fric.label) == ("mu0", "mu0.3")
        # the same engine, contact law, wall and step: only mu differs
        a, b = control.overrides, fric.overrides
        assert a["wall"]["friction"] == 0.0 and b["wall"]["friction"] == 0.3
        assert {**a["wall"], "friction": None} == {**b["wall"], "friction": None}
        assert a["plant"] == b["plant"] and a["plant"]["engine"] == "mujoco"


def test_expected_faults_are_named_per_arm_never_by_wildcard():
    from hybrid_impedance.studies.bench.expected import EXPECTED_FAULTS

    for (c, s, a), (kinds, why) in EXPECTED_FAULTS.items():
        # a cell whose variants end in different faults names each kind, never a wildcard
        for kind in (kinds,) if isinstance(kinds, str) else kinds:
            assert "*" not in (c, s, a, kind) and a in DEFAULT_ARMS and why
            assert expected_reason(c, s, a, kind) == why
            assert expected_reason(c, s, "an_arm_nobody_ran", kind) is None
        assert expected_reason(c, s, a, "non_finite") is None  # another kind is reported


# --------------------------------------------------------------------------- the envelope


def _env_row(comp, scenario, seed, sse, values=None, status="ok"):
    return {"arm": "a", "scenario": scenario, "variant": "", "values": values or {},
            "seed": seed, "compensator": comp, "status": status, "sse_fe": sse}


def test_the_robustness_envelope_on_a_closed_form():
    """SSE(f_e) = s0 · 1.5^d at delay d and s0 · (100 / f)^2 at bandwidth f: by hand.

    Within 2× of the ideal median s0 while 1.5^d ≤ 2 (d ≤ 1.71: largest 1) and
    (100 / f)^2 ≤ 2 (f ≥ 70.7 Hz: lowest tested 100).
    """
    from hybrid_impedance.studies.bench.envelope import envelope, envelope_markdown

    rows = []
    for comp, s0 in (("p", 2.0), ("q", 5.0)):
        for seed in range(3):
            jitter = 1.0 + 0.01 * seed
            rows.append(_env_row(comp, "paper", seed, s0 * jitter))
            for d in (1, 2, 3):
                rows.append(_env_row(comp, "delay", seed, s0 * 1.01 * 1.5 ** d,
                                     {"delay": d, "loop_delay": 2 * d}))
            for f in (400.0, 200.0, 100.0, 50.0, 20.0):
                rows.append(_env_row(comp, "actuator", seed, s0 * 1.01 * (100 / f) ** 2,
                                     {"bandwidth": f}))
    # q: seed 2 faults at 400 Hz (no bandwidth passes), and passes at delay 3 but not 2
    # (a pass after a failure does not extend the envelope)
    for r in rows:
        if r["compensator"] == "q" and r["scenario"] == "actuator" and r["seed"] == 2 \
                and r["values"]["bandwidth"] == 400.0:
            r["status"] = "fault"
        if r["compensator"] == "q" and r["scenario"] == "delay" and r["values"]["delay"] == 3:
            r["sse_fe"] = 5.0
    env = {e.compensator: e for e in envelope(rows, ["p", "q"])}
    assert env["p"].ideal == pytest.approx(2.0 * 1.01)
    assert env["p"].max_delay == 1 and env["p"].min_bandwidth == 100.0
    assert env["p"].delays == {1.0: True, 2.0: False, 3.0: False}
    assert env["q"].max_delay == 1 and env["q"].delays[3.0] is True
    assert env["q"].min_bandwidth == np.inf
    md = envelope_markdown(list(env.values()))
    assert "| p | 2.02 | 1 (tested 1, 2, 3) | 100 Hz (tested 400, 200, 100, 50, 20) |" in md
    assert "| q | 5.05 | 1 (tested 1, 2, 3) | none passes" in md
    # a compensator whose every delay fails at the first: 0; no realism rows: no envelope
    worse = [dict(r, sse_fe=100.0) if r["scenario"] == "delay" else r for r in rows]
    assert {e.compensator: e.max_delay for e in envelope(worse)} == {"p": 0.0, "q": 0.0}
    assert envelope([r for r in rows if r["scenario"] == "paper"]) is None


def test_the_envelope_figure_is_written(tmp_path):
    from hybrid_impedance.studies.bench.envelope import Envelope
    from hybrid_impedance.studies.bench.figures import envelope_figure

    env = [Envelope("a", "p", 2.0, {1.0: True}, {200.0: True}, 1.0, 200.0),
           Envelope("a", "q", 5.0, {1.0: False}, {200.0: False}, 0.0, np.inf)]
    path = envelope_figure(env, tmp_path / "envelope_a.png", title="a")
    assert path.is_file() and path.stat().st_size > 1000


# --------------------------------------------------------------------------- the tuning


def _bowl(best, failing=()):
    """A closed-form runner: SSE = 1 + (log2(g / best))^2 per seed; ``failing`` values fault."""
    calls = []

    def run(comp, sections, seeds):
        calls.append([s["gain"] for s in sections])
        return [[("fault", 1.0) if s["gain"] in failing else
                 ("ok", 1.0 + np.log2(s["gain"] / best) ** 2 + 0.01 * k)
                 for k, _ in enumerate(seeds)] for s in sections]
    return run, calls


def test_tuning_grows_its_grid_until_the_optimum_is_interior():
    from hybrid_impedance.studies.bench.tune import Axis, Candidate, tune

    cand = Candidate({"type": "x"}, (Axis("gain", (1.0, 2.0, 4.0), high=64.0, why="Nyquist"),))
    run, calls = _bowl(16.0)
    res = tune("x", cand, (1000, 1001, 1002), runner=run)
    # 4 is best of (1, 2, 4): add 8; then 8 is best: add 16; then 16: add 32; 16 interior
    assert calls == [[1.0, 2.0, 4.0], [8.0], [16.0], [32.0]]
    assert res.section == {"type": "x", "gain": 16.0}
    assert res.axes[0].where == "interior" and res.scores[(16.0,)] == pytest.approx(1.01)
    # the optimum beyond the bound stops at the bound, and says why
    run, calls = _bowl(1000.0)
    res = tune("x", cand, (1000,), runner=run, max_rounds=10)
    assert res.best == (64.0,) and res.axes[0].where == "bound" and res.axes[0].why == "Nyquist"
    # downwards, and a candidate with a faulted seed is out (it brackets the optimum)
    run, calls = _bowl(0.25, failing=(0.5,))
    res = tune("x", cand, (1000, 1001), runner=run)
    assert calls == [[1.0, 2.0, 4.0], [0.5]] and res.scores[(0.5,)] == np.inf
    assert res.best == (1.0,) and res.axes[0].where == "interior"
    # out of rounds at an edge: says so
    run, calls = _bowl(16.0)
    res = tune("x", cand, (1000,), runner=run, max_rounds=2)
    assert calls == [[1.0, 2.0, 4.0], [8.0]] and res.best == (8.0,)
    assert res.axes[0].where == "edge" and "after 2 rounds" in res.axes[0].why
    # saturation: a score that stops falling (a bound that no longer binds) keeps the value
    # before the one that gained < 1 %
    def flat(comp, sections, seeds):
        return [[("ok", 10.0 / min(s["gain"], 4.0) - 0.001 * s["gain"])] for s in sections]
    res = tune("x", cand, (1000,), runner=flat)
    # 4 -> 2.496, 8 -> 2.492 (0.16 % lower): saturated at 4
    assert res.best == (4.0,) and res.axes[0].where == "saturated"
    assert "no longer binds" in res.axes[0].why and res.axes[0].tested == [1.0, 2.0, 4.0, 8.0]
    # nothing completes: the grid grows downwards, then says so and chooses nothing
    run, calls = _bowl(1.0, failing=(0.5, 1.0, 2.0, 4.0))
    res = tune("x", cand, (1000,), runner=run, max_rounds=2)
    assert calls == [[1.0, 2.0, 4.0], [0.5]] and res.best is None
    assert res.axes[0].where == "none_ok" and "kept" in res.axes[0].why



# --------------------------------------------------------------------------- running


def _small():
    return build_grid(["paper"], ["paper"], ["none", "time_delay"], 3, duration=0.3)


def _deterministic(rows):
    return [{k: v for k, v in r.items() if k not in DETERMINISTIC_EXCLUDE} for r in rows]


def test_resume_after_an_interruption_equals_an_uninterrupted_run(tmp_path):
    grid = _small()
    whole = run_bench(grid, tmp_path / "whole", workers=1, progress=False)
    assert whole.ran == 3 and [r["status"] for r in whole.rows] == ["ok"] * 6
    assert all(r["loop_s"] > 0 for r in whole.rows) and whole.rows[0]["cost_us"] == 0.0

    def stop(point, rows):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_bench(grid, tmp_path / "cut", workers=1, progress=False, on_point=stop)
    journal = (tmp_path / "cut" / "journal.jsonl").read_text().splitlines()
    assert len(journal) == 2  # the header and the one point that finished
    with open(tmp_path / "cut" / "journal.jsonl", "a") as f:
        f.write('{"point": "torn')  # a line being written when the process was killed
    again = run_bench(_small(), tmp_path / "cut", workers=1, progress=False)
    assert again.skipped == 1 and again.ran == 2
    assert _deterministic(again.rows) == _deterministic(whole.rows)
    assert run_bench(_small(), tmp_path / "cut", workers=1, progress=False).ran == 0


_KILLED_RUN = """
import sys
from hybrid_impedance.studies.bench.grid import build_grid
from hybrid_impedance.studies.bench.runner import run_bench
grid = build_grid(["paper"], ["paper"], ["none", "time_delay"], 6, duration=0.3)
run_bench(grid, sys.argv[1], workers=1, progress=False)
"""


def test_a_killed_run_resumes_without_losing_a_row(tmp_path):
    """SIGKILL (no handler runs) mid-way, then the same grid again: every row, once."""
    import os
    import signal
    import subprocess
    import sys
    import time

    grid = build_grid(["paper"], ["paper"], ["none", "time_delay"], 6, duration=0.3)
    out = tmp_path / "cut"
    journal = out / "journal.jsonl"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_RUN, str(out)],
                            start_new_session=True, cwd=ROOT)
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 120 and proc.poll() is None:
            if journal.exists() and journal.read_text().count("\n") >= 2:
                break  # the header and one point
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    lines = journal.read_text().count("\n")
    assert 2 <= lines < 1 + len(grid.points), lines  # killed mid-way
    again = run_bench(grid, out, workers=1, progress=False)
    assert again.skipped == lines - 1 and again.ran == len(grid.points) - again.skipped
    whole = run_bench(grid, tmp_path / "whole", workers=1, progress=False)
    assert len(again.rows) == len(whole.rows) == 2 * len(grid.points)
    assert _deterministic(again.rows) == _deterministic(whole.rows)
    header, done = __import__("hybrid_impedance.studies.bench.runner", fromlist=["x"]).read_journal(
        journal)
    assert sorted(done) == sorted(p.key for p in grid.points)  # each point journaled once


def _slow_point(payload):
    """A worker function that takes 2 s a point (module level: the spawned workers import it)."""
    import time

    time.sleep(2.0)
    return [{"point": payload["point"], "case": c, "status": "ok", "error_type": None,
             "error": None, "wall_s": 2.0} for c in payload["cases"]]


def test_an_interrupt_stops_the_local_workers():
    """An interrupt ends the run at once: the workers are stopped, not left to run the queue.

    Before, the executor only cancelled the points not yet handed out; its workers ran
    on through the queued ones (their rows lost) and the command's exit waited for them:
    57 s after a SIGINT on a larger grid, measured. (A real SIGINT's timing depends on
    the load; the interrupt here is raised where the command's would be, deterministically.)
    """
    import multiprocessing
    import time

    from hybrid_impedance.studies.sweep import run_payloads

    def stop(point, rows):
        raise KeyboardInterrupt

    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_payloads([{"point": i, "cases": ["c"]} for i in range(12)], fn=_slow_point,
                     workers=2, progress=False, on_point=stop)
    while multiprocessing.active_children() and time.monotonic() - t0 < 30:
        time.sleep(0.1)
    assert multiprocessing.active_children() == []
    assert time.monotonic() - t0 < 8  # the 12 points' 12 s on 2 workers did not run


def test_another_grid_in_the_same_folder_is_refused_unless_forced(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["--arms", "paper", "--scenarios", "paper", "--compensators", "none",
            "--seeds", "1", "--quick", "--workers", "1", "--no-progress", "--no-figures",
            "--out", str(out)]
    assert cli_bench.main(argv) == 0
    capsys.readouterr()
    for name in ("results.csv", "results.parquet", "leaderboard.md", "journal.jsonl",
                 "meta.json"):
        assert (out / name).is_file(), name
    assert len(list((out / "traces").glob("*.npz"))) == 1
    other = [a if a != "none" else "time_delay" for a in argv]
    _one_line_exit_2(capsys, other, "another grid", "--force")
    assert cli_bench.main(other + ["--force"]) == 0


def test_the_kernel_cache_probe_names_a_kernel_that_exists():
    """The executor runs the first point in the parent only when the kernel cache is empty."""
    from hybrid_impedance.studies.sweep.execute import KERNEL_PROBE

    module, name = KERNEL_PROBE.split(".")
    source = (ROOT / "hybrid_impedance" / "kernels" / f"{module}.py").read_text()
    assert f"\ndef {name}(" in source


def test_quick_covers_every_cell_ok_or_an_expected_fault(tmp_path):
    """The issue's acceptance test: every registered compensator × scenario × shipped arm."""
    out = tmp_path / "quick"
    assert cli_bench.main(["--quick", "--workers", "2", "--no-progress", "--out",
                           str(out)]) == 0
    import csv

    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet").to_pylist()
    with open(out / "results.csv") as f:
        assert len(list(csv.DictReader(f))) == len(table)
    cells = {(r["compensator"], r["scenario"], r["arm"]) for r in table}
    assert cells == {(c, s, a) for c in COMPENSATORS.names() for s in SCENARIOS.names()
                     for a in DEFAULT_ARMS}
    for r in table:
        if r["status"] == "ok":
            continue
        kind = json.loads(r["fault"])["kind"] if r.get("fault") else None
        assert r["status"] == "fault" and expected_reason(
            r["compensator"], r["scenario"], r["arm"], kind), r
    assert np.isfinite([r["sse_fe"] for r in table]).all()
    figs = {p.name for p in (out / "figures").glob("*.png")}
    assert {f"heatmap_{a}.png" for a in DEFAULT_ARMS} <= figs


def test_the_gains_file_records_held_out_tuning_seeds():
    from hybrid_impedance.studies.bench.grid import DEFAULT_SEEDS, load_tuning

    rec = load_tuning()
    seeds = rec["seeds"]
    assert seeds and min(seeds) >= MAX_SEEDS  # disjoint from every benchmark seed
    assert not set(seeds) & set(range(DEFAULT_SEEDS))
    assert rec["scenario"] == "sensing" and rec["overrides"] == {"sensors": {"delay": 1}}
    gains = load_gains()
    for comp, axes in rec["compensators"].items():
        for key, a in axes.items():
            assert gains[comp][key] == a["chosen"], (comp, key, a)
            assert a["optimum"] == "interior" or a.get("why"), (comp, key, a)
            if a["optimum"] != "none_ok":  # else the previous gain is kept, and said so
                assert a["chosen"] in a["tested"]
