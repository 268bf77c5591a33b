"""The passivity layers (issue 28): the energy tank's bounds and books, the guard's detector.

Properties from the sources: the tank's energy stays in [0, T_max] (Ferraguti et al.
2013, Schindlbeck & Haddadin 2015); the energy the controller delivers into the
environment over a window is bounded by what the tank held and harvested, on a
10⁶ N/m wall and under a sensing delay; the guard's sliding DFT is the DFT of its
window, finds a synthetic oscillation's frequency within one bin and stays quiet on
a clean force.
"""

import math

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main
from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.control.passivity import (
    EnergyTank,
    OscillationGuard,
    PassivityLayers,
    TaskEnergy,
    python_layers,
    task_energy,
)
from hybrid_impedance.errors import ConfigError, ParameterError
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.kernels import passivity as kp
from hybrid_impedance.registry import SENSORS, SensorContext
from hybrid_impedance.schema.config import merge, parse_config
from hybrid_impedance.simulation.loop import simulate

from .conftest import PAPER, PUMA

DT = 1e-3


def _paper(over: dict, case: str = "without_nn"):
    raw = yaml.safe_load(PAPER.read_text())
    raw["robot"]["urdf"] = str(PUMA)
    return parse_config(merge(raw, over)).cases[case]


# ----------------------------------------------------------------- the tank's kernel


def test_gate_is_smooth_and_bounded():
    """α(T): 0 at and below low, 1 at and above high, C¹ (zero slope) at both ends."""
    g = [kp.smooth_gate(T, 0.1, 0.3) for T in np.linspace(0, 0.4, 401)]
    assert g[0] == 0.0 and g[100] == 0.0 and g[300] == 1.0 and g[-1] == 1.0
    assert np.all(np.diff(g) >= 0)
    h = 1e-7
    for T in (0.1, 0.3):  # one-sided slopes vanish at the joins
        assert abs(kp.smooth_gate(T + h, 0.1, 0.3) - kp.smooth_gate(T - h, 0.1, 0.3)) < 1e-10
    assert kp.smooth_gate(0.2, 0.1, 0.3) == pytest.approx(0.5, abs=1e-15)


def _step(T, params, dx, de, f_d, phi, tau_c=None, dq=None, kf=1.0, kb=1.0, kf_prev=1.0):
    tau_c = np.zeros(2) if tau_c is None else tau_c
    dq = np.zeros(2) if dq is None else dq
    force = np.array([1.0, 0.0])
    Md, Bd, Kd = np.array([2.5, 2.5]), np.array([50.0, 50.0]), np.array([250.0, 250.0])
    out = np.zeros(4)
    kp.tank_step(T, params, force, Md, Bd, Kd, dx, de, np.zeros(2), f_d, phi, dq, tau_c,
                 kf, kb, kf_prev, out)
    return out


def test_tank_step_closed_form():
    """One sample by hand: p = ẋ_f (f_d + M_d Φ_f) − M_d Φ_i ė_i + q̇ᵀτ_c, h = B_d ė_i²."""
    params = np.array([1.0, 0.0, 0.0, 0.0, DT])  # T_max 1 J, gate always open
    dx, de = np.array([0.02, -0.1]), np.array([0.0, 0.05])
    f_d, phi = np.array([10.0, 0.0]), np.array([0.4, -2.0])
    tau_c, dq = np.array([1.0, -2.0]), np.array([0.3, 0.1])
    out = _step(0.5, params, dx, de, f_d, phi, tau_c, dq)
    p = 0.02 * (10 + 2.5 * 0.4) + 2.5 * 2.0 * 0.05 + (0.3 - 0.2)
    h = 50 * 0.05 ** 2
    assert out[0] == 1.0
    assert out[2] == pytest.approx(p, rel=1e-14) and out[3] == pytest.approx(h, rel=1e-14)
    assert out[1] == pytest.approx(0.5 + DT * (h - p), rel=1e-14)
    # with harvest: all, the force row's damping too
    out = _step(0.5, np.array([1.0, 0.0, 0.0, 1.0, DT]), dx, de, f_d, phi, tau_c, dq, kb=2.0,
                kf=0.5)
    assert out[3] == pytest.approx(h + 2.0 / 0.5 * 50 * 0.02 ** 2, rel=1e-14)


def test_tank_never_leaves_its_bounds_and_pays_what_it_had():
    """10⁴ random samples: 0 ≤ T ≤ T_max, and a period's payment α p dt never exceeds T."""
    rng = np.random.default_rng(3)
    params = np.array([0.05, 0.005, 0.02, 1.0, DT])
    T, seen_zero_gate, seen_cap = 0.05, False, False
    for _ in range(10_000):
        dx, de = rng.normal(0, 0.5, 2), rng.normal(0, 0.5, 2)
        f_d, phi = rng.normal(0, 200, 2), rng.normal(0, 50, 2)
        tau_c, dq = rng.normal(0, 20, 2), rng.normal(0, 2, 2)
        kf = rng.uniform(0.25, 1.0)
        out = _step(T, params, dx, de, f_d, phi, tau_c, dq, kf=kf, kb=1.5, kf_prev=kf)
        alpha, Tn, p, h = out
        assert 0.0 <= alpha <= 1.0
        assert 0.0 <= Tn <= params[0]
        if p > 0:
            assert alpha * p * DT <= T * (1 + 1e-12)
            seen_cap |= alpha < kp.smooth_gate(T, 0.005, 0.02)
        seen_zero_gate |= T <= 0.005
        T = Tn
    assert seen_cap and seen_zero_gate  # both limits were exercised


def test_lowering_the_force_gain_is_paid_from_the_tank():
    """κ_f 1 → 0.5 at speed ẋ costs ½ M_d ẋ² (1/0.5 − 1), a variable inertia's energy."""
    params = np.array([1.0, 0.0, 0.0, 0.0, DT])
    z = np.zeros(2)
    out = _step(0.5, params, np.array([0.2, 0.0]), z, z, z, kf=0.5, kf_prev=1.0)
    assert out[1] == pytest.approx(0.5 - 0.5 * 2.5 * 0.04 * (2 - 1), rel=1e-14)


# ----------------------------------------------------------------- the guard's detector


def test_sliding_dft_is_the_dft_of_its_window():
    """After every sample the sliding bins equal numpy's FFT of the last N samples."""
    N, rng = 32, np.random.default_rng(1)
    ks = np.arange(0, N)
    ring, D = np.zeros((N, 2)), np.zeros((N, 2), dtype=complex)
    tw = np.exp(2j * np.pi * ks / N)
    x = rng.normal(size=(200, 2))
    head = 0
    for n in range(200):
        head = kp.sdft_update(ring, head, x[n], D, tw)
        win = np.vstack([np.zeros((max(0, N - 1 - n), 2)), x[max(0, n - N + 1):n + 1]])
        assert np.allclose(D, np.fft.fft(win, axis=0), atol=1e-10)


@pytest.mark.parametrize("f0", [62.5, 100.0, 171.0, 333.3, 487.0])
def test_guard_finds_the_frequency_within_one_bin(f0):
    """A 2 N oscillation at f0 on top of a 10 N force: engaged, reported within one bin."""
    g = OscillationGuard(threshold=0.5, persist=0.0)
    layers = PassivityLayers(None, g, np.array([True]), [2.5], [50.0], [250.0], DT)
    z = np.zeros(1)
    for k in range(400):
        f = np.array([10.0 + 2.0 * math.sin(2 * math.pi * f0 * k * DT + 0.3)])
        layers.apply(np.zeros(1), np.zeros(1), np.zeros(0), z, z, z, f, np.array([10.0]),
                     np.zeros(0))
    engaged = [e for e in layers.events if e.kind == "guard_engaged"]
    assert len(engaged) == 1
    ev = engaged[0]
    assert abs(ev.values["frequency"] - f0) <= ev.values["bin_width"]
    # the band's RMS of a sinusoid is its amplitude / √2 (Hann, at or between bins)
    assert layers.log().band_rms[-1] == pytest.approx(2.0 / math.sqrt(2), rel=0.25)
    assert layers.log().kappa_f[-1] == g.force_gain_min
    assert layers.log().kappa_b[-1] == g.damping_max


def test_guard_does_nothing_on_a_clean_force():
    """The paper's cycloidal 0 → 10 N ramp, a 2 Hz sway and a 1 mN noise: never engaged."""
    g = OscillationGuard(threshold=1.0)
    layers = PassivityLayers(None, g, np.array([True, False]), [2.5] * 2, [50.0] * 2,
                             [250.0] * 2, DT)
    rng = np.random.default_rng(0)
    z = np.zeros(2)
    xdd = np.zeros(2)
    for k in range(3000):
        s = k * DT / 3.0
        f = 10 * (s - math.sin(2 * math.pi * s) / (2 * math.pi)) + 0.5 * math.sin(4 * math.pi * k
                                                                                  * DT)
        fe = np.array([f + 1e-3 * rng.normal(), 0.0])
        xdd[:] = 1.0
        layers.apply(xdd, np.zeros(2), np.zeros(0), z, z, z, fe, np.array([f, 0.0]), np.zeros(0))
    log = layers.log()
    assert layers.events == []
    assert np.all(log.kappa_f == 1.0) and np.all(log.kappa_b == 1.0)
    assert log.band_rms.max() < 0.1 * g.threshold


def test_guard_restores_the_gains_with_hysteresis():
    """Engage on a burst, hold while the band is between release and threshold, then restore."""
    g = OscillationGuard(threshold=1.0, release=0.5, persist=0.0, hold=0.05, ramp=0.01)
    layers = PassivityLayers(None, g, np.array([True]), [2.5], [50.0], [250.0], DT)
    z = np.zeros(1)
    amp = np.r_[np.full(300, 3.0), np.full(300, 1.0), np.zeros(400)]  # 3 → 1 (0.71 RMS) → 0
    for k, a in enumerate(amp):
        f = np.array([5.0 + a * math.sin(2 * math.pi * 125.0 * k * DT)])
        layers.apply(np.zeros(1), np.zeros(1), np.zeros(0), z, z, z, f, np.array([5.0]),
                     np.zeros(0))
    kinds = [(e.kind, e.t) for e in layers.events]
    assert [k for k, _ in kinds] == ["guard_engaged", "guard_released"]
    assert kinds[1][1] > 0.6 + 0.05  # not while 0.71 N RMS (above release) was in the band
    log = layers.log()
    assert log.kappa_f[-1] == 1.0 and log.kappa_b[-1] == 1.0
    assert np.max(np.abs(np.diff(log.kappa_f))) <= (1 - g.force_gain_min) / 10 + 1e-15


# ----------------------------------------------------------------- in closed loop


STIFF = {"wall": {"Ke1": 1e6, "Ke2": 1e6}, "simulation": {"integration_step": 1e-4}}
TANK = {"passivity": {"type": "energy_tank", "bound": 0.2, "low": 0.0, "high": 0.1}}


def _run(over: dict):
    case = _paper(over)
    sc = build_case(case)
    ctl = sc.controller(NoCompensator(sc.task.m))
    r = simulate(sc.plant, ctl, sc.reference, sc.q0, limits=sc.limits,
                 sensors=SENSORS.build(sc.sensors, SensorContext(sc.robot.n, sc.dt)),
                 payload=sc.payload)
    return sc, ctl, r


@pytest.mark.parametrize("extra", [{}, {"sensors": {"delay": 2}}], ids=["ideal", "delay2"])
def test_tank_bounds_the_energy_delivered_into_a_stiff_wall(extra):
    """On the 10⁶ N/m wall, with and without a 2-sample delay, at every window [a, b]:

    what the tank paid ≤ T(a) + H(a, b) (its books), and the energy the wall took,
    ∫ f dδ, ≤ T(a) + S(a) + H(a, b) with S the rendered storage (the passivity bound).
    """
    sc, ctl, r = _run(merge(merge(STIFF, {"controller": TANK}), extra))
    assert r.completed
    L, dt, k = ctl.layers.log(), sc.dt, len(r.t)
    assert np.all(L.T >= 0) and np.all(L.T <= TANK["passivity"]["bound"])
    assert L.alpha.min() < 1.0  # the tank was drawn low enough to scale
    f, d = r.f_contact[:k], r.penetration[:k]
    E_wall = np.r_[0.0, np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(d))]
    H = np.r_[0.0, np.cumsum(L.h[:k - 1] * dt)]
    paid = np.r_[0.0, np.cumsum(L.alpha[:k - 1] * L.p[:k - 1] * dt)]
    fm, g = sc.task.force_mask, sc.gains
    S = 0.5 * ((g.Md * r.dx[:k] ** 2 / L.kappa_f[:k, None]) * fm).sum(1) \
        + 0.5 * ((g.Md * r.de[:k] ** 2 + g.Kd * r.e[:k] ** 2) * ~fm).sum(1)
    for a in range(0, k - 1, 7):
        assert np.all(paid[a + 1:] - paid[a] <= L.T[a] + H[a + 1:] - H[a] + 1e-12)
        assert np.all(E_wall[a + 1:] - E_wall[a] <= L.T[a] + S[a] + H[a + 1:] - H[a])


def test_both_layers_off_are_the_plain_controller():
    """Without a ``controller`` section the case dumps as before and takes the compiled path."""
    case = _paper({})
    assert "controller" not in case.model_dump(mode="json")
    sc = build_case(case)
    assert sc.controller(NoCompensator(sc.task.m)).compiled() is not None
    on = build_case(_paper({"controller": TANK}))
    # a layer on runs inside the compiled step (tests/test_passivity_compiled.py), unless
    # its Python path is forced
    assert on.controller(NoCompensator(on.task.m)).compiled() is not None
    with python_layers():
        assert on.controller(NoCompensator(on.task.m)).compiled() is None


def test_guard_quiets_the_bounce_on_the_stiff_wall():
    """On the 10⁶ N/m wall the tool bounces (contact lost again and again); the guard engages
    at a frequency in its band and fewer contacts are lost."""
    _, _, plain = _run(STIFF)
    _, ctl, guarded = _run(merge(STIFF, {"controller": {"guard": {"type": "oscillation"}}}))
    lost = [sum(e.kind == "contact_lost" for e in r.events) for r in (plain, guarded)]
    engaged = [e for e in ctl.layers.events if e.kind == "guard_engaged"]
    assert engaged and all(40.0 <= e.values["frequency"] <= 500.0 for e in engaged)
    assert lost[1] < lost[0]


# ----------------------------------------------------------------- bad input


@pytest.mark.parametrize("section,expect", [
    ({"passivity": {"type": "energy_bucket"}}, "controller.passivity.type"),
    ({"passivity": {"type": "energy_tank", "bound": 0.0}}, "controller.passivity.bound"),
    ({"passivity": {"type": "energy_tank", "bound": -1.0}}, "controller.passivity.bound"),
    ({"guard": {"type": "oscillation", "band": [40.0, 800.0]}}, "controller.guard.band"),
    ({"guard": {"type": "osc"}}, "controller.guard.type"),
])
def test_bad_layer_input_is_one_line_exit_2(tmp_path, capsys, section, expect):
    raw = yaml.safe_load(PAPER.read_text())
    raw["robot"]["urdf"] = str(PUMA)
    raw["controller"] = section
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    code = main([str(cfg), "--out", str(tmp_path / "run"), "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and expect in err and "Traceback" not in err, err


def test_guard_band_above_nyquist_names_the_period():
    with pytest.raises(ConfigError, match="controller.guard.band: f_hi 800 Hz is above the "
                                          "Nyquist rate 500 Hz"):
        build_case(_paper({"controller": {"guard": {"type": "oscillation",
                                                        "band": [40.0, 800.0]}}}))


def test_settings_refuse_their_domain():
    with pytest.raises(ParameterError, match="bound"):
        EnergyTank(bound=0.0)
    with pytest.raises(ParameterError, match="low"):
        EnergyTank(bound=1.0, low=0.5, high=0.2)
    with pytest.raises(ParameterError, match="release"):
        OscillationGuard(release=1.0)
    with pytest.raises(ParameterError, match="DC"):
        OscillationGuard(band=(10.0, 200.0)).bins(DT)


# ----------------------------------------------------------------- the tank's bound from the task


def test_task_energy_is_its_closed_form():
    """E = Σ_i ½ K_d,i max|x_d,i − x_d,i(0)|² + Σ_f max f_d,f² / K_d,f, on a random reference."""
    rng = np.random.default_rng(3)
    N, force = 50, np.array([True, False, False, True])
    Kd = np.array([300.0, 250.0, 10.0, 80.0])
    x_d, f_d = rng.normal(size=(N, 4)), rng.normal(size=(N, 4)) * 5
    e = task_energy(force, Kd, x_d, f_d)
    spring = sum(0.5 * Kd[i] * max(abs(x_d[k, i] - x_d[0, i]) for k in range(N)) ** 2
                 for i in (1, 2))
    work = sum(max(f_d[k, f] ** 2 for k in range(N)) / Kd[f] for f in (0, 3))
    assert math.isclose(e.spring, spring, rel_tol=1e-12)
    assert math.isclose(e.force, work, rel_tol=1e-12)
    assert e.total == e.spring + e.force
    # the force rows' positions and the impedance rows' forces are not read
    x2, f2 = x_d.copy(), f_d.copy()
    x2[:, force] += 7.0 * rng.normal(size=(N, 2))
    f2[:, ~force] = 1e3
    assert task_energy(force, Kd, x2, f2) == e


def test_default_bound_is_the_paper_task_s_energy():
    """The paper's task: the tool slides 0.432 m along the wall against K_d = 250 N/m and
    presses 10 N with K_d = 250 N/m on the normal: ½·250·0.432² + 10²/250 = 23.728 J; the
    gate's top is a quarter of it; an explicit bound overrides the task's."""
    sc = build_case(_paper({"controller": {"passivity": {"type": "energy_tank"}}}))
    tank = sc.layers.passivity
    assert math.isclose(tank.bound, 0.5 * 250 * 0.432 ** 2 + 10.0 ** 2 / 250, rel_tol=1e-9)
    assert tank.high == 0.25 * tank.bound and tank.T0 == tank.bound
    ctl = sc.controller(NoCompensator(sc.task.m))
    assert ctl.layers.T == tank.bound
    given = build_case(_paper({"controller": TANK})).layers.passivity
    assert (given.bound, given.high) == (0.2, 0.1)
    assert EnergyTank(bound=2.0).resolved(TaskEnergy(50.0, 1.0)).bound == 2.0
    assert EnergyTank().resolved(TaskEnergy(3.0, 1.0)) == EnergyTank(bound=4.0, high=1.0)


def test_default_bound_refuses_a_task_without_energy_and_initial_above_it():
    """No excursion and no target force: the task's energy is 0 J, a bound must be given;
    an ``initial`` above the task's energy is refused at its key."""
    still = {"task": {"motion": None, "force": None},
             "controller": {"passivity": {"type": "energy_tank"}}}
    with pytest.raises(ConfigError, match="controller.passivity.bound: the task's energy "
                                          "is 0 J"):
        build_case(_paper(still))
    with pytest.raises(ConfigError, match="controller.passivity.initial"):
        build_case(_paper({"controller": {"passivity": {"type": "energy_tank",
                                                            "initial": 100.0}}}))
    with pytest.raises(ParameterError, match="resolve"):
        _ = EnergyTank().T0


def test_bench_controller_option_adds_each_compensator_with_its_layers():
    """``--controller-option passivity both``: every compensator again as +tank, +tank+guard."""
    from hybrid_impedance.studies.bench.grid import build_grid

    grid = build_grid(["paper"], ["paper"], ["none", "nn"], 1, layers=["passivity", "both"],
                      validate=False)
    assert grid.compensators == ["none", "nn", "none+tank", "nn+tank", "none+tank+guard",
                                 "nn+tank+guard"]
    cases = grid.points[0].config["cases"]
    assert cases["nn+tank"]["compensator"] == cases["nn"]["compensator"]
    assert cases["nn+tank"]["controller"] == {"passivity": {"type": "energy_tank"}}
    assert "controller" not in cases["nn"]
    cfg = parse_config(grid.points[0].config, grid.points[0].base_dir)
    assert cfg.cases["none+tank+guard"].controller.on and not cfg.cases["none"].controller.on
    with pytest.raises(ConfigError, match="--controller-option: unknown option 'tank'"):
        build_grid(["paper"], ["paper"], ["none"], 1, layers=["tank"], validate=False)


def test_idle_layers_change_nothing_to_the_last_bit():
    """A guard that never engages and a tank that never runs low (α = κ_f = κ_b = 1): the
    torques of every sample equal the plain controller's exactly, with the paper's network
    (the layers' Python path against the compiled step) and on the stiff wall."""
    from hybrid_impedance.experiment.run import run_case

    idle = {"passivity": {"type": "energy_tank", "bound": 1e9, "high": 1.0},
            "guard": {"type": "oscillation", "threshold": 1e9}}
    for case in ("with_nn", "without_nn"):
        over = {} if case == "with_nn" else STIFF
        plain = run_case(_paper(over, case)).result
        layered = run_case(_paper(merge(over, {"controller": idle}), case)).result
        assert np.array_equal(plain.tau, layered.tau) and np.array_equal(plain.f_e, layered.f_e)


def test_hic_bench_controller_option_flag(capsys):
    """The flag reaches the grid (``--dry-run`` lists the layered cases); a bad one is exit 2."""
    from hybrid_impedance.cli import bench as cli_bench

    argv = ["--arms", "paper", "--scenarios", "paper", "--compensators", "none", "--seeds", "1"]
    assert cli_bench.main(argv + ["--controller-option", "guard", "--dry-run"]) == 0
    assert "(none, none+guard)" in capsys.readouterr().out
    assert cli_bench.main(argv + ["--controller-option", "tank", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--controller-option: unknown option 'tank'" in err, err


def test_fused_step_is_the_composition_of_its_kernels():
    """``layers_step`` = sdft_update → band_power → guard_step → tank_step → apply_layers,
    bit for bit, over 600 random samples with both layers on (the guard engaging)."""
    rng = np.random.default_rng(5)
    m, n = 3, 4
    force = np.array([0.0, 1.0, 1.0])
    Md, Bd, Kd = np.full(m, 2.5), np.full(m, 50.0), np.full(m, 250.0)
    layers = PassivityLayers(EnergyTank(bound=0.05, high=0.02),
                             OscillationGuard(threshold=1.0, persist=0.0),
                             force.astype(bool), Md, Bd, Kd, DT)
    rows = np.flatnonzero(force)
    ring, D = np.zeros((layers.N, 2)), np.zeros((layers.k1 - layers.k0 + 3, 2), dtype=complex)
    per_bin, gstate, tout = np.zeros(layers.k1 - layers.k0 + 1), np.array([0.0, 0, 1, 1]), \
        np.zeros(4)
    head, T, kf_prev, engaged = 0, 0.05, 1.0, 0
    for k in range(600):
        dx, de, e = rng.normal(0, 0.05, m), rng.normal(0, 0.05, m), rng.normal(0, 0.01, m)
        f_e = 10 + 3 * math.sin(2 * math.pi * 150 * k * DT) + rng.normal(0, 0.1, m)
        f_d, phi = np.full(m, 10.0), rng.normal(0, 1, m)
        dq, tau_c = rng.normal(0, 0.5, n), rng.normal(0, 2, n)
        ref = [v.copy() for v in (np.ones(m), phi, tau_c)]
        if k == 0:
            ring[:] = f_e[rows]
        head = kp.sdft_update(ring, head, f_e[rows].copy(), D, layers._twiddle)
        P, _ = kp.band_power(D, layers._weight, layers._scale, per_bin)
        engaged += abs(kp.guard_step(P, layers._gp, gstate))
        alpha = kp.tank_step(T, layers._tp, force, Md, Bd, Kd, dx, de, e, f_d, ref[1], dq,
                             ref[2], gstate[2], gstate[3], kf_prev, tout)
        kp.apply_layers(force, Md, Bd, dx, f_e, f_d, alpha, gstate[2], gstate[3], ref[0],
                        ref[1], ref[2])
        T, kf_prev = tout[1], gstate[2]
        got = [np.ones(m), phi.copy(), tau_c.copy()]
        assert layers.apply(got[0], got[1], got[2], dx, de, e, f_e, f_d, dq) == alpha
        assert all(np.array_equal(a, b) for a, b in zip(got, ref)) and layers.T == T
    assert engaged >= 1 and layers.log().alpha.min() < 1.0


# ----------------------------------------------------------------- the benchmark's books


def test_layered_case_names_map_to_their_compensator():
    from hybrid_impedance.studies.bench.layers import layer_suffix, plain_compensator

    assert [layer_suffix(c) for c in ("nn", "nn+tank", "nn+guard", "nn+tank+guard")] == \
        [None, "tank", "guard", "tank+guard"]
    assert plain_compensator("time_delay+tank+guard") == "time_delay"
    assert plain_compensator("nn") == "nn" and plain_compensator("+tank") == "+tank"


def test_a_layered_case_inherits_its_compensator_s_expected_faults():
    from hybrid_impedance.studies.bench.expected import expected_reason, unexpected

    plain = expected_reason("time_delay", "delay", "paper", "torque_divergence")
    assert plain is not None
    for suffix in ("tank", "guard", "tank+guard"):
        assert expected_reason(f"time_delay+{suffix}", "delay", "paper",
                               "torque_divergence") == plain
    # another kind, or a cell without an entry for the plain compensator: not expected
    assert expected_reason("time_delay+tank", "delay", "paper", "position_limit") is None
    assert expected_reason("time_delay+tank", "delay", "ur5_wall", "velocity_limit") is None
    assert expected_reason("none+tank", "delay", "paper", "torque_divergence") is None
    # a layered case's own entry (the guard's fault under delay, where plain nn has none)
    own = expected_reason("nn+tank+guard", "delay", "paper", "velocity_limit")
    assert own is not None and "guard" in own
    assert expected_reason("nn", "delay", "paper", "velocity_limit") is None
    row = {"compensator": "none+tank+guard", "scenario": "stiffness", "arm": "paper",
           "status": "fault", "fault": {"kind": "torque_divergence"}}
    assert unexpected([row]) == [row]


def _row(comp: str, seed: int, sse: float, status: str = "ok", **metrics) -> dict:
    return {"arm": "paper", "scenario": "stiffness", "variant": "1e6", "seed": seed,
            "compensator": comp, "status": status, "sse_fe": sse, **metrics}


def test_the_leaderboard_compares_a_layered_case_with_itself_without_layers():
    """nn+guard's ratio is to nn at the same seed (not to none); a layered fault is +∞ and
    counted; the overshoot and the losses after settling read plain → layered."""
    from hybrid_impedance.studies.bench.leaderboard import (
        layered_markdown,
        layered_stats,
        leaderboard_markdown,
    )

    rows = []
    for s in range(3):
        rows += [_row("none", s, 1000.0 * (s + 1)),
                 _row("nn", s, 100.0 * (s + 1), impact_overshoot=40.0,
                      contact_losses_after_settling=170, first_settling_time=0.5),
                 _row("nn+guard", s, 0.5 * (s + 1), impact_overshoot=4.0,
                      contact_losses_after_settling=s, first_settling_time=0.4)]
    rows.append(_row("nn+tank", 0, 50.0, impact_overshoot=4.0))
    rows.append(_row("nn+tank", 1, float("nan"), status="fault"))
    rows.append(_row("nn+tank", 2, 150.0, first_settling_time=None,
                     contact_losses_after_settling=None))
    stats = layered_stats(rows)[("paper", "stiffness", "1e6")]
    by = {r["layers"]: r for r in stats}
    assert set(by) == {"guard", "tank"} and all(r["compensator"] == "nn" for r in stats)
    g = by["guard"]
    assert g["ratio"].median == pytest.approx(0.005) and g["ratio"].n == 3
    assert g["plain_score"] == 200.0 and g["faults"] == 0
    assert g["impact_overshoot"] == (40.0, 4.0)
    assert g["contact_losses_after_settling"] == (170, 1)
    t = by["tank"]
    assert t["faults"] == 1 and t["ratio"].median == pytest.approx(0.5)  # 0.5, +∞, 0.5
    assert t["unsettled"] == (0, 1)
    md = layered_markdown(rows)
    assert "| stiffness 1e6 | nn | guard | 200 | 0.005 | 40 → 4 | 170 → 1 | 0, 0 |" in md
    assert "(0 → 1 unsettled)" in md
    assert md in leaderboard_markdown(rows)
    assert layered_markdown([r for r in rows if "+" not in r["compensator"]]) == ""


@pytest.mark.parametrize("period,nyquist", [(1e-3, 500.0), (2e-3, 250.0), (5e-4, 1000.0)])
def test_the_default_band_ends_at_the_control_period_s_nyquist_rate(period, nyquist):
    """The default band is [40 Hz, 1/(2 dt)]: at 1 kHz the old 40–500 Hz, and a 500 Hz or
    2 kHz loop builds (a band fixed at 500 Hz was refused at 500 Hz)."""
    sim = {"simulation": {"control_period": period, "integration_step": min(period, 1e-3),
                          "duration": 0.1}}
    sc = build_case(_paper(merge(sim, {"controller": {"guard": {"type": "oscillation"}}})))
    assert sc.layers.guard.band == (40.0, nyquist)
    N, k0, k1 = sc.layers.guard.bins(period)
    assert k1 == N // 2 and k0 == 3  # 40 Hz over bins of 1/(N dt) = 15.6 Hz: the third
    assert OscillationGuard().band_at(period) == (40.0, nyquist)


def test_the_default_threshold_is_a_tenth_of_the_largest_target_force():
    """The paper's 10 N target: 1 N RMS, the value the guard was measured with; a 25 N
    target: 2.5 N; no force target: refused at the key; a given threshold is kept."""
    guard = {"controller": {"guard": {"type": "oscillation"}}}
    # the sampled cycloid ends at 9.9999999998 N (its last sample is 1 ms short of 3 s)
    assert build_case(_paper(guard)).layers.guard.threshold == pytest.approx(1.0, rel=1e-9)
    harder = merge(guard, {"task": {"force": {"end": 25.0}}})
    assert build_case(_paper(harder)).layers.guard.threshold == pytest.approx(2.5, rel=1e-9)
    given = merge(harder, {"controller": {"guard": {"threshold": 0.3}}})
    assert build_case(_paper(given)).layers.guard.threshold == 0.3
    with pytest.raises(ConfigError, match="controller.guard.threshold: the task's largest "
                                          "target force is 0 N"):
        build_case(_paper(merge(guard, {"task": {"force": None}})))
    with pytest.raises(ParameterError, match="resolved"):
        PassivityLayers(None, OscillationGuard(), np.array([True]), [1.0], [1.0], [1.0], DT)
