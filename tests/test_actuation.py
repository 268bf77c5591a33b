"""The actuators between the command and the joints (issue 26 item 1): delay, lag, noise, ripple.

Each key against its closed form on the :class:`Actuator` itself, then on both
engines through an identity: a plant with actuators equals the ideal plant driven by the
torques the actuators say they applied, and the all-off case is the ideal plant bit
for bit.
"""

import math

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main
from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.errors import ParameterError
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.experiment.run import run_case
from hybrid_impedance.plants import PinocchioPlant
from hybrid_impedance.plants.actuation import ActuationSpec, Actuator, RippleSpec
from hybrid_impedance.plants.environments import FreeSpace
from hybrid_impedance.robot.model import Friction
from hybrid_impedance.schema.config import parse_config

from .conftest import PAPER, short_case

DT = 1e-3


def _applied(spec: ActuationSpec, commands: np.ndarray, substeps: int = 1,
             q: np.ndarray | None = None) -> np.ndarray:
    """(N, substeps, n) torques the actuator applies to commands (N, n), at angles q (N, n)."""
    act = Actuator(spec, commands.shape[1])
    q = np.zeros_like(commands) if q is None else q
    out = np.empty((len(commands), substeps, commands.shape[1]))
    for k, tau in enumerate(commands):
        act.command(tau)
        for j in range(substeps):
            out[k, j] = act.step(DT / substeps, q[k])
    return out


def test_ideal_actuation_is_the_default_and_builds_no_actuator(puma):
    assert ActuationSpec().ideal and not ActuationSpec(delay=1).ideal
    assert not ActuationSpec(ripple=RippleSpec(amplitude=0.1)).ideal
    plant = PinocchioPlant(puma, Friction(), FreeSpace(), actuation=ActuationSpec())
    assert plant.actuator is None and plant.compiled(DT) is not None
    plant = PinocchioPlant(puma, Friction(), FreeSpace(), actuation=ActuationSpec(noise=0.1))
    pk = plant.compiled(DT)  # the compiled actuators: a noise draw per period, the applied view
    assert plant.actuator is not None and pk.before_period is not None and pk.applied is not None


@pytest.mark.parametrize("d", [1, 2, 3])
def test_delay_shifts_the_applied_torque_by_exactly_d_samples(rng, d):
    cmd = rng.normal(size=(40, 3))
    out = _applied(ActuationSpec(delay=d), cmd)[:, 0]
    assert np.array_equal(out[d:], cmd[:-d])        # τ computed at k acts at k + d
    assert np.array_equal(out[:d], np.repeat(cmd[:1], d, axis=0))  # the first held before


@pytest.mark.parametrize("f_c,substeps", [(50.0, 1), (20.0, 4), (200.0, 2)])
def test_lag_step_response_is_one_minus_exp_at_the_samples(f_c, substeps):
    """z(t) = 1 − e^{−t/T} at every step's end; the step applies z's exact mean over it."""
    T, h = 1.0 / (2 * math.pi * f_c), DT / substeps
    act = Actuator(ActuationSpec(bandwidth=f_c), 2)
    act.command(np.zeros(2))                        # steady state at 0 ...
    act.step(h, np.zeros(2))
    assert np.array_equal(act.lag_state, np.zeros(2))
    step = np.array([1.0, -2.0])
    t = 0.0
    for _k in range(30):                            # ... then a step at t = 0
        act.command(step)
        for _ in range(substeps):
            out = act.step(h, np.zeros(2)).copy()
            # the mean of 1 − e^{−s/T} over [t, t + h]
            mean = 1.0 - T / h * (np.exp(-t / T) - np.exp(-(t + h) / T))
            assert np.allclose(out, mean * step, rtol=0, atol=1e-14)
            t += h
            assert np.allclose(act.lag_state, (1.0 - np.exp(-t / T)) * step, rtol=0,
                               atol=1e-14)


def test_no_lag_is_the_limit_of_a_fast_lag():
    cmd = np.random.default_rng(0).normal(size=(20, 2))
    fast = _applied(ActuationSpec(bandwidth=1e7), cmd[:, :] * 1.0)[:, 0]
    assert np.allclose(fast[1:], cmd[1:], atol=1e-4 * np.abs(cmd).max())


def test_lag_and_delay_compose():
    cmd = np.zeros((20, 1))
    cmd[1:] = 1.0
    both = _applied(ActuationSpec(delay=2, bandwidth=50.0), cmd)[:, 0, 0]
    lag = _applied(ActuationSpec(bandwidth=50.0), cmd)[:, 0, 0]
    assert np.array_equal(both[2:], lag[:-2]) and np.array_equal(both[:3], np.zeros(3))
    assert lag[1] > 0  # the step acts within its own period, not one step late


def test_noise_has_its_sigma_is_held_and_reproducible_by_seed():
    N, sigma = 40_000, 0.7
    cmd = np.ones((N, 2))
    out = _applied(ActuationSpec(noise=sigma, seed=3), cmd, substeps=2)
    w = out - 1.0
    assert np.array_equal(w[:, 0], w[:, 1])         # drawn once per control sample
    s = w[:, 0].std(axis=0)
    # the sample σ of N normal draws is within 4 standard errors σ/√(2N) of σ
    assert np.all(np.abs(s - sigma) < 4 * sigma / math.sqrt(2 * N))
    assert np.all(np.abs(w[:, 0].mean(axis=0)) < 4 * sigma / math.sqrt(N))
    assert abs(np.corrcoef(w[:-1, 0, 0], w[1:, 0, 0])[0, 1]) < 4 / math.sqrt(N)  # white
    again = _applied(ActuationSpec(noise=sigma, seed=3), cmd[:100], substeps=2)
    assert np.array_equal(again, out[:100])
    other = _applied(ActuationSpec(noise=sigma, seed=4), cmd[:100], substeps=2)
    assert not np.allclose(other, out[:100])


def test_ripple_is_its_closed_form(rng):
    q = rng.uniform(-np.pi, np.pi, (50, 3))
    cmd = rng.normal(size=(50, 3))
    rp = RippleSpec(amplitude=0.4, periods=36, phase=0.3)
    out = _applied(ActuationSpec(ripple=rp), cmd, q=q)[:, 0]
    assert np.allclose(out, cmd + 0.4 * np.sin(36 * q + 0.3), rtol=0, atol=1e-15)


@pytest.mark.parametrize("make,key", [
    (lambda: ActuationSpec(delay=-1), "delay"),
    (lambda: ActuationSpec(delay=1.5), "delay"),
    (lambda: ActuationSpec(bandwidth=0.0), "bandwidth"),
    (lambda: ActuationSpec(noise=-0.1), "noise"),
    (lambda: RippleSpec(amplitude=-1.0), "amplitude"),
    (lambda: RippleSpec(periods=0), "periods"),
    (lambda: ActuationSpec(delay=10).check(DT, 10), "delay"),
    (lambda: ActuationSpec(bandwidth=500.0).check(DT, 10), "bandwidth"),
])
def test_bad_actuation_names_its_key(make, key):
    with pytest.raises(ParameterError) as exc:
        make()
    assert exc.value.key == key


# --------------------------------------------------------------------------- on the engines

def _commands(n: int, N: int) -> np.ndarray:
    t = np.arange(N)[:, None] * DT
    return 5.0 * np.sin(2 * np.pi * 3 * t + np.arange(n)) + 20.0


def _drive(plant, commands, q0, substeps=1):
    """The states (N + 1, n) of a plant under the commands, and what it says it applied."""
    plant.reset(q0, np.zeros(len(q0)))
    qs, applied = [plant.sense().q.copy()], []
    for tau in commands:
        step = plant.advance(tau, DT)
        applied.append(tau if step.tau_applied is None else step.tau_applied)
        qs.append(plant.sense().q.copy())
    return np.array(qs), np.array(applied)


def _plants(engine: str, puma, actuation):
    if engine == "pinocchio":
        return (PinocchioPlant(puma, Friction(1.0, 0.5), FreeSpace(), actuation=actuation),
                PinocchioPlant(puma, Friction(1.0, 0.5), FreeSpace()))
    from hybrid_impedance.plants.mujoco import MujocoPlant
    from hybrid_impedance.plants.options import MujocoOptions

    # one MuJoCo step per period: the applied torque is held over the whole period
    opt = MujocoOptions(timestep=DT)
    return (MujocoPlant(puma, Friction(1.0, 0.5), FreeSpace(), opt, DT, actuation=actuation),
            MujocoPlant(puma, Friction(1.0, 0.5), FreeSpace(), opt, DT))


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
@pytest.mark.parametrize("actuation", [
    ActuationSpec(delay=2), ActuationSpec(bandwidth=50.0), ActuationSpec(noise=0.5, seed=1),
    ActuationSpec(ripple=RippleSpec(0.3, 36)),
    ActuationSpec(delay=1, bandwidth=100.0, noise=0.2, ripple=RippleSpec(0.1, 8, 1.0)),
], ids=["delay", "lag", "noise", "ripple", "all"])
def test_each_engine_applies_what_its_actuators_say(puma, engine, actuation):
    """The plant with actuators = the ideal plant driven by the applied torques, bit for bit."""
    real, ideal = _plants(engine, puma, actuation)
    q0, cmd = np.array([-1.0, 2.0]), _commands(2, 60)
    q_real, applied = _drive(real, cmd, q0)
    q_ideal, _ = _drive(ideal, applied, q0)
    assert np.array_equal(q_real, q_ideal)
    # and the applied torque is the actuator's closed form of the commands at those states
    expect = _applied(actuation, cmd, q=q_real[:-1])[:, 0]
    assert np.array_equal(applied, expect)
    if actuation.delay:
        assert np.array_equal(applied[actuation.delay:, :],
                              expect[actuation.delay:]) and not np.allclose(applied, cmd)


def test_pinocchio_substeps_take_the_lag_per_integration_step(puma):
    spec = ActuationSpec(bandwidth=50.0)
    real = PinocchioPlant(puma, Friction(), FreeSpace(), substeps=4, actuation=spec)
    act = Actuator(spec, 2)
    q0, cmd = np.array([-1.0, 2.0]), _commands(2, 30)
    real.reset(q0, np.zeros(2))
    ideal = PinocchioPlant(puma, Friction(), FreeSpace())
    ideal.reset(q0, np.zeros(2))
    for tau in cmd:
        real.advance(tau, DT)
        act.command(tau)
        for _ in range(4):  # the ideal plant, one integration step at a time
            ideal.advance(act.step(DT / 4, ideal.sense().q).copy(), DT / 4)
    assert np.array_equal(real.sense().q, ideal.sense().q)


# --------------------------------------------------------------------------- the config

def test_all_off_is_todays_run_bit_for_bit_and_saves_no_key():
    base = short_case(PAPER, "without_nn", 0.4)
    off = short_case(PAPER, "without_nn", 0.4, plant={"actuation": {"delay": 0, "noise": 0.0}})
    assert "actuation" not in off.model_dump(mode="json")["plant"]
    a, b = run_case(base).result, run_case(off).result
    assert b.tau_applied is None
    for name in ("q", "dq", "tau", "f_e", "eps"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)


def test_a_run_logs_the_applied_torque_and_seeds_the_noise_from_the_case():
    case = short_case(PAPER, "without_nn", 0.3, plant={"actuation": {"delay": 2, "noise": 0.1}})
    assert "actuation" in case.model_dump(mode="json")["plant"]
    r = run_case(case).result
    assert r.completed and r.tau_applied is not None
    w = r.tau_applied[2:] - r.tau[:-2]              # the delayed command plus the noise
    assert 0.05 < w.std() < 0.2
    again = run_case(case).result
    assert np.array_equal(again.tau_applied, r.tau_applied)
    other = run_case(case.model_copy(update={"seed": 1})).result
    assert not np.array_equal(other.tau_applied, r.tau_applied)
    sc = build_case(case)
    assert sc.plant.actuator.seed == case.seed  # type: ignore[attr-defined]


def test_the_applied_torque_is_in_the_runs_csv(tmp_path):
    from hybrid_impedance.experiment.run_folder import write_case_csv

    r = run_case(short_case(PAPER, "without_nn", 0.1,
                            plant={"actuation": {"bandwidth": 50.0}})).result
    write_case_csv(tmp_path / "log.csv", r)
    log = np.genfromtxt(tmp_path / "log.csv", delimiter=",", names=True)
    assert np.allclose(log["tau_applied_2"], r.tau_applied[:, 1], rtol=1e-9, atol=0)
    write_case_csv(tmp_path / "ideal.csv", run_case(short_case(PAPER, "without_nn", 0.1)).result)
    assert "tau_applied" not in (tmp_path / "ideal.csv").read_text().splitlines()[0]


def _cfg_with(tmp_path, actuation, **sim):
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str((PAPER.parent / cfg["robot"]["urdf"]).resolve())
    cfg["plant"] = {"actuation": actuation}
    cfg["simulation"].update(sim)
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.mark.parametrize("actuation,sim,expect", [
    ({"delay": -1}, {}, "plant.actuation.delay"),
    ({"delay": 3000}, {}, "plant.actuation.delay"),
    ({"delay": 10}, {"duration": 0.01}, "plant.actuation.delay"),
    ({"bandwidth": 500.0}, {}, "plant.actuation.bandwidth"),
    ({"bandwidth": 300.0}, {"control_period": 0.002, "integration_step": 0.001},
     "plant.actuation.bandwidth"),
    ({"noise": -0.5}, {}, "plant.actuation.noise"),
    ({"ripple": {"periods": 0, "amplitude": 1.0}}, {}, "plant.actuation.ripple.periods"),
    ({"dealy": 1}, {}, "plant.actuation.dealy"),
])
def test_bad_actuation_config_is_one_line_exit_2(tmp_path, capsys, actuation, sim, expect):
    path = _cfg_with(tmp_path, actuation, **sim)
    assert main([str(path), "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert expect in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_actuation_round_trips_through_the_config():
    case = short_case(PAPER, "without_nn", 0.3, plant={"actuation": {
        "delay": 1, "bandwidth": 80.0, "noise": 0.2,
        "ripple": {"amplitude": 0.1, "periods": 12, "phase": 0.5}}})
    raw = case.model_dump(mode="json")
    back = parse_config(dict(raw, name="x", cases={"c": {}})).cases["c"]
    assert back.plant.actuation == case.plant.actuation  # type: ignore[union-attr]
    assert back.plant.actuation.ripple == RippleSpec(0.1, 12, 0.5)  # type: ignore[union-attr]


@pytest.mark.parametrize("actuation", [
    {"delay": 2}, {"bandwidth": 50.0}, {"noise": 0.3},
    {"ripple": {"amplitude": 0.3, "periods": 36}},
    {"delay": 1, "bandwidth": 100.0, "noise": 0.2, "ripple": {"amplitude": 0.1, "periods": 8}},
], ids=["delay", "lag", "noise", "ripple", "all"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_the_compiled_period_runs_the_same_actuators(actuation, substeps):
    """The fused kernels (kernels.plant.actuate_*) against the protocol's Actuator."""

    case = short_case(PAPER, "without_nn", 0.4, plant={"actuation": actuation},
                      simulation={"integration_step": 0.001 / substeps})
    sc = build_case(case)
    comp = NoCompensator(sc.task.m)
    fast = sc.run(comp)
    assert sc.plant.compiled(sc.dt) is not None and sc.controller(comp).compiled() is not None
    slow_sc = build_case(case)
    slow_sc.plant.compiled = lambda dt: None  # type: ignore[method-assign]  # the protocol
    slow = slow_sc.run(comp)
    assert fast.completed and slow.completed
    for name in ("q", "dq", "ddq", "tau", "tau_applied", "f_e", "eps"):
        assert np.allclose(getattr(fast, name), getattr(slow, name), rtol=1e-12, atol=1e-12,
                           equal_nan=True), name
