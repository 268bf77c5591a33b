"""Sensors between the plant and the controller, and the acceleration estimators of ε."""

import numpy as np
import pytest
import yaml
from scipy import signal

import hybrid_impedance as hi
from hybrid_impedance.cli import main
from hybrid_impedance.control.estimators import (
    AccelerationSpec,
    FilteredDifference,
    FiniteDifference,
    IdealAcceleration,
    KinematicKalman,
    TaskSample,
)
from hybrid_impedance.control.filters import SOSFilter, lowpass_sos
from hybrid_impedance.errors import ParameterError
from hybrid_impedance.experiment.run_folder import write_case_csv
from hybrid_impedance.simulation.sensors import (
    EncoderSpec,
    ForceSensorSpec,
    Sensors,
    SensorSpec,
)

from .conftest import PAPER, PUMA

DT = 1e-3


def _run(spec: SensorSpec, q, dq, w):
    """Measurements of the sequences q (N, n), dq (N, n), w (N, 6)."""
    s = Sensors(spec, q.shape[1], DT)
    out = [s.measure(k, q[k], dq[k], w[k]) for k in range(len(q))]
    return (np.array([m.q for m in out]), np.array([m.dq for m in out]),
            np.array([m.w_e for m in out]))


# --------------------------------------------------------------------------- sensors


def test_ideal_sensors_return_the_very_arrays():
    s = Sensors(SensorSpec(), 2, DT)
    q, dq, w = np.ones(2), np.zeros(2), np.arange(6.0)
    m = s.measure(0, q, dq, w)
    assert m.q is q and m.dq is dq and m.w_e is w
    assert SensorSpec().ideal and not SensorSpec(delay=1).ideal


def test_quantizer_error_is_uniform_within_half_a_count(rng):
    counts = 4096
    dQ = 2 * np.pi / counts
    N = 200_000
    q = rng.uniform(-np.pi, np.pi, (N, 1))
    spec = SensorSpec(EncoderSpec(counts_per_rev=counts))
    qm, _, _ = _run(spec, q, np.zeros_like(q), np.zeros((N, 6)))
    err = (qm - q).ravel()
    assert np.allclose(qm / dQ, np.round(qm / dQ), atol=1e-9)  # whole counts
    assert np.max(np.abs(err)) <= dQ / 2 * (1 + 1e-9)
    # uniform on [−Δ/2, Δ/2]: mean 0, variance Δ²/12
    assert abs(err.mean()) < 4 * dQ / np.sqrt(12 * N)
    assert err.var() == pytest.approx(dQ**2 / 12, rel=0.02)


def test_finite_difference_velocity_of_quantized_positions():
    t = np.arange(500) * DT
    w = 0.7
    q = np.column_stack([w * t, -2 * w * t])
    dq = np.tile([w, -2 * w], (len(t), 1))
    _, dqm, _ = _run(SensorSpec(EncoderSpec(velocity="finite_difference")), q, dq,
                     np.zeros((len(t), 6)))
    assert np.allclose(dqm, dq, rtol=1e-9)
    # quantized: each difference is a whole number of counts per period, and the
    # mean over the run is the true velocity to within one count over the run
    counts = 2**14
    dQ = 2 * np.pi / counts
    _, dqm, _ = _run(SensorSpec(EncoderSpec(counts, "finite_difference")), q, dq,
                     np.zeros((len(t), 6)))
    assert np.allclose(dqm[1:] * DT / dQ, np.round(dqm[1:] * DT / dQ), atol=1e-6)
    assert np.abs(dqm[1:].mean(axis=0) - [w, -2 * w]).max() <= dQ / (DT * (len(t) - 1)) + 1e-12


def test_noise_statistics_bias_and_reproducibility():
    N = 100_000
    b = (1.5, -0.5, 0.25)
    spec = SensorSpec(EncoderSpec(velocity_noise=0.02),
                      ForceSensorSpec(noise=0.5, torque_noise=0.0, bias=b), seed=7)
    q = np.zeros((N, 2))
    w = np.tile([3.0, 0.0, -1.0, 0.0, 0.0, 0.0], (N, 1))
    _, dqm, wm = _run(spec, q, q, w)
    noise = wm[:, :3] - w[:, :3] - np.array(b)
    assert np.abs(noise.mean(axis=0)).max() < 4 * 0.5 / np.sqrt(N)
    assert noise.std(axis=0) == pytest.approx([0.5] * 3, rel=0.02)
    assert np.all(wm[:, 3:] == 0.0)  # no torque noise asked for
    assert dqm.std(axis=0) == pytest.approx([0.02] * 2, rel=0.02)
    # white: no correlation between neighbouring samples
    assert abs(np.corrcoef(noise[1:, 0], noise[:-1, 0])[0, 1]) < 4 / np.sqrt(N)
    # the same seed gives the same draws, another seed others
    again = _run(spec, q[:100], q[:100], w[:100])[2]
    assert np.array_equal(again, wm[:100])
    other = _run(SensorSpec(spec.encoder, spec.force, seed=8), q[:100], q[:100], w[:100])[2]
    assert not np.allclose(other, wm[:100])


def test_first_order_filter_step_is_the_exact_exponential():
    fc = 20.0
    spec = SensorSpec(force=ForceSensorSpec(filter="first_order", cutoff=fc))
    N = 200
    w = np.zeros((N, 6))
    w[1:, 0] = 1.0
    _, _, wm = _run(spec, np.zeros((N, 1)), np.zeros((N, 1)), w)
    k = np.arange(N - 1)
    # y_k = 1 − exp(−ω_c k dt) after a unit step at sample 1 (ZOH discretisation)
    expected = 1.0 - np.exp(-2 * np.pi * fc * DT * (k + 1))
    assert np.allclose(wm[1:, 0], expected, atol=1e-12)
    assert wm[0, 0] == 0.0


def test_butterworth_filter_matches_scipy_and_attenuates_noise(rng):
    fc, order = 50.0, 4
    sos = lowpass_sos("butterworth", fc, DT, order)
    _, h = signal.sosfreqz(sos, worN=[fc], fs=1 / DT)
    assert abs(h[0]) == pytest.approx(1 / np.sqrt(2), rel=1e-9)  # −3 dB at the cut-off
    x = rng.standard_normal((5000, 3))
    f = SOSFilter(sos, 3)
    y = np.array([f(xk) for xk in x])
    zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
    ref, _ = signal.sosfilt(sos, x, axis=0, zi=zi)
    assert np.allclose(y, ref, atol=1e-12)
    # white noise of variance 1 comes out with variance Σ h_k² (h: impulse response)
    imp = signal.sosfilt(sos, np.r_[1.0, np.zeros(2000)])
    assert y[200:].var(axis=0) == pytest.approx([np.sum(imp**2)] * 3, rel=0.1)


def test_delay_shifts_by_whole_samples_and_holds_the_first():
    N, d = 50, 3
    q = np.arange(N, dtype=float)[:, None] * 0.01
    qm, _, _ = _run(SensorSpec(delay=d), q, q, np.zeros((N, 6)))
    assert np.array_equal(qm[d:], q[:-d])
    assert np.all(qm[:d] == q[0])


# --------------------------------------------------------------------------- estimators


def _estimators():
    return [IdealAcceleration(DT), FiniteDifference(DT),
            FilteredDifference(DT, "butterworth", cutoff=40.0, order=3),
            FilteredDifference(DT, "savgol", window=11, polyorder=2),
            KinematicKalman(DT)]


def _feed(est, x, dx):
    est.reset(TaskSample(x[0], dx[0], dx[0]))
    return np.array([est.update(TaskSample(x[k], dx[k], dx[k])) for k in range(1, len(x))])


@pytest.mark.parametrize("est", _estimators(), ids=lambda e: type(e).__name__
                         + getattr(e, "method", ""))
def test_estimators_are_causal(est):
    N, k0 = 400, 200
    x = np.zeros((N, 2))
    dx = np.zeros((N, 2))
    dx[k0:, 0] = 1.0            # a velocity step at sample k0 on axis 0
    x[k0:, 0] = (np.arange(N - k0) + 1) * DT
    a = _feed(est, x, dx)       # a[j] is the estimate after sample j + 1
    assert np.all(a[:k0 - 1] == 0.0)   # nothing before the step
    assert np.any(a[k0 - 1:, 0] != 0.0)  # a response after it
    assert np.all(a[:, 1] == 0.0)      # and only on its axis
    # changing the future leaves the past unchanged
    dx2, x2 = dx.copy(), x.copy()
    dx2[k0:] = -3.0
    b = _feed(est, x2, dx2)    # (reset starts it afresh)
    assert np.array_equal(a[:k0 - 1], b[:k0 - 1])


def test_estimators_on_known_signals():
    t = np.arange(2000) * DT
    c = 0.8
    dx = (c * t**2)[:, None]    # a quadratic velocity: ẍ = 2 c t
    x = (c * t**3 / 3)[:, None]
    # the finite difference is the exact mean over the interval, c (t_k + t_{k−1})
    fd = _feed(FiniteDifference(DT), x, dx)[:, 0]
    assert np.allclose(fd, c * (t[1:] + t[:-1]), rtol=1e-6)
    # a quadratic Savitzky–Golay fit differentiates a quadratic exactly (once its window is full)
    sg = _feed(FilteredDifference(DT, "savgol", window=9, polyorder=2), x, dx)[:, 0]
    assert np.allclose(sg[8:], 2 * c * t[9:], rtol=1e-6)
    # the Kalman filter tracks the ramp of acceleration after its transient
    kf = _feed(KinematicKalman(DT, jerk_psd=1e2), x, dx)[:, 0]
    assert np.allclose(kf[1000:], 2 * c * t[1001:], atol=0.02)
    # the low-passed difference lags a ramp by its group delay but has unit DC gain
    bw = _feed(FilteredDifference(DT, "butterworth", cutoff=20.0, order=2), x, dx)[:, 0]
    lag = np.sqrt(2) / (2 * np.pi * 20.0)  # a 2nd-order Butterworth's delay on a ramp, s
    assert np.allclose(bw[1000:], 2 * c * (t[1001:] - DT / 2 - lag), atol=2e-3)


def test_ideal_estimator_reads_the_true_velocity():
    est = IdealAcceleration(DT)
    est.reset(TaskSample(np.zeros(1), np.zeros(1), np.zeros(1)))
    a = est.update(TaskSample(np.zeros(1), np.array([5.0]), np.array([1e-3])))
    assert a[0] == pytest.approx(1.0)


# --------------------------------------------------------------------------- closed loop


def _puma_hold(duration=2.5, **kw):
    arm = hi.load_urdf(PUMA, "tool")
    return hi.ContactExperiment(
        robot=arm,
        wall=hi.Wall(point=[0.432, 0.0, 0.0], normal=[-1.0, 0.0, 0.0], tangent=[0.0, 0.0, 1.0],
                     Ke1=1e4, Ke2=1e4, Be=100.0),
        task=hi.Task(force_axes=["z"], impedance_axes=["x"], Md=[2.5, 2.5], Kd=[250.0, 250.0],
                     start=hi.Pose([0.432, 0.0, 0.2]), seed_posture=[-1.0, 2.0],
                     force=hi.Ramp(10.0, duration=0.5)),
        simulation=hi.Simulation(duration=duration), **kw)


def test_force_sensor_bias_gives_the_predicted_steady_state_error():
    """A bias b on the measured normal force, exact model, no friction, at rest.

    eq 15 feeds the measured wrench forward (Jᵀ(f_e + b)), so the arm feels
    an extra push Jᵀ b; with an exact model, at rest, the task acceleration is
    ẍ = ẍ_t + Λ⁻¹ b_task (Λ⁻¹ = J_t M⁻¹ J_tᵀ). At steady state ẍ = 0, so
    ẍ_t = −Λ⁻¹ b_task, and eq 11 on the force row, M_d ẍ_t = f_d − (f_e + b),
    gives the true force error

        f_d − f_e = b (1 − M_d (Λ⁻¹)_zz),

    and eq 13 on the impedance row, M_d ẍ_t = K_d e, the position error
    e_x = −M_d (Λ⁻¹ b_task)_x / K_d. (The force loop regulates the measured
    force; the feedforward of the bias is what makes the error differ from b.)
    """
    b = 2.0
    exp = _puma_hold(sensors=SensorSpec(force=ForceSensorSpec(bias=(b, 0.0, 0.0))))
    run = exp.run(hi.NoCompensation())
    r = run.result
    assert r.completed
    # the measured force is the true one plus the bias on task z, exactly
    assert np.allclose(r.f_e_meas[:, 0] - r.f_e[:, 0], b, atol=1e-9)
    sc = exp.built()
    st = sc.estimate.state(r.q[-1], np.zeros(2))
    J_t = sc.task.project(st.J)
    A = J_t @ st.M_inv @ J_t.T             # Λ⁻¹, task order (z, x)
    Md, Kd = 2.5, 250.0
    fe_err = b * (1 - Md * A[0, 0])
    e_x = -Md * A[1, 0] * b / Kd
    tail = slice(-200, None)
    assert abs(fe_err - b) > 0.2 * b        # the prediction is not simply b
    assert np.mean(r.f_d[tail, 0] - r.f_e[tail, 0]) == pytest.approx(fe_err, abs=0.01 * b)
    assert np.mean(r.e[tail, 1]) == pytest.approx(e_x, abs=0.02 * abs(e_x) + 1e-7)


def test_sensed_signals_are_logged_beside_the_true_ones(tmp_path):
    spec = SensorSpec(EncoderSpec(2**16, "finite_difference"),
                      ForceSensorSpec(noise=0.2, filter="butterworth", cutoff=100.0), delay=1,
                      acceleration=AccelerationSpec("kalman"))
    exp = _puma_hold(duration=0.3, sensors=spec)
    r = exp.run(hi.NoCompensation()).result
    assert r.completed
    # the measured positions are the true ones one sample late, quantized
    dQ = 2 * np.pi / 2**16
    assert np.allclose(r.q_meas[1:], np.round(r.q[:-1] / dQ) * dQ, atol=1e-12)
    # the true task force is the plant's contact force
    assert np.allclose(r.f_e[:, 0], r.f_contact, atol=1e-9)
    assert not np.allclose(r.f_e_meas[:, 0], r.f_e[:, 0])
    path = tmp_path / "log.csv"
    write_case_csv(path, r)
    header = path.read_text().splitlines()[0].split(",")
    for col in ("q_1", "q_meas_1", "dq_meas_2", "x_meas_z", "dx_meas_x", "f_e_meas_z", "f_e"):
        assert col in header


def test_ideal_sensors_with_any_estimator_but_ideal_change_nothing_else():
    """With ideal sensors the measured velocity is the true one: the finite
    difference estimator gives exactly the ideal one's run."""
    a = _puma_hold(duration=0.4).run(hi.NeuralNetwork(init="random")).result
    b = _puma_hold(duration=0.4, sensors=SensorSpec(
        acceleration=AccelerationSpec("finite_difference"))).run(
        hi.NeuralNetwork(init="random")).result
    assert np.array_equal(a.eps, b.eps) and np.array_equal(a.f_e, b.f_e)
    assert a.q_meas is None and a.f_e_meas is None


# --------------------------------------------------------------------------- bad input


# the core names its own parameter (the config key below ``sensors.`` of the
# object); the schema adds the path (test_bad_sensor_config_is_one_line_exit_2)
@pytest.mark.parametrize("make,key", [
    (lambda: ForceSensorSpec(noise=-0.1), "noise"),
    (lambda: ForceSensorSpec(filter="butterworth"), "cutoff"),
    (lambda: SensorSpec(delay=1.5), "delay"),
    (lambda: EncoderSpec(counts_per_rev=0), "counts_per_rev"),
    (lambda: AccelerationSpec("magic"), "estimator"),
    (lambda: Sensors(SensorSpec(force=ForceSensorSpec(filter="butterworth", cutoff=500.0)),
                     2, DT), "force.cutoff"),
    (lambda: AccelerationSpec("kalman", jerk_psd=-1.0).build(DT), "jerk_psd"),
])
def test_bad_sensor_spec_names_its_key(make, key):
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")) as exc:
        make()
    assert exc.value.key == key


def _cfg_with(tmp_path, sensors):
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str((PAPER.parent / cfg["robot"]["urdf"]).resolve())
    cfg["sensors"] = sensors
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.mark.parametrize("sensors,expect", [
    ({"force": {"noise": -1.0}}, "sensors.force.noise"),
    ({"encoder": {"velocity_noise": -0.1}}, "sensors.encoder.velocity_noise"),
    ({"force": {"filter": "butterworth", "cutoff": 500.0}}, "sensors.force.cutoff"),
    ({"force": {"filter": "first_order", "cutoff": 800.0}}, "Nyquist"),
    ({"acceleration": {"estimator": "filtered", "cutoff": 600.0}},
     "sensors.acceleration.cutoff"),
    ({"delay": 1.5}, "sensors.delay"),
    ({"acceleration": {"estimator": "magic"}}, "sensors.acceleration.estimator"),
    ({"encoder": {"counts_per_rev": 0}}, "sensors.encoder.counts_per_rev"),
])
def test_bad_sensor_config_is_one_line_exit_2(tmp_path, capsys, sensors, expect):
    path = _cfg_with(tmp_path, sensors)
    assert main([str(path), "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert expect in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_sensors_round_trip_through_the_config():
    from hybrid_impedance.schema.config import parse_config

    acc = AccelerationSpec("filtered", method="savgol", window=9)
    spec = SensorSpec(EncoderSpec(2**18, "finite_difference"),
                      ForceSensorSpec(noise=0.3, bias=(0.5, 0.0, 0.0), filter="first_order",
                                      cutoff=80.0), delay=2, acceleration=acc, seed=5)
    exp = _puma_hold(sensors=spec)
    raw = exp.spec({"without_nn": hi.NoCompensation()}).raw
    back = parse_config(raw).cases["without_nn"].sensors
    assert back == spec and back.acceleration == acc
    # ideal sensors leave the config as it was (no sensors section)
    assert "sensors" not in _puma_hold().spec({"c": hi.NoCompensation()}).raw


# --------------------------------------------------------------------------- no oracle by default

@pytest.mark.parametrize("sensors,expect", [
    ({}, IdealAcceleration),                                   # ideal sensors: as always
    ({"delay": 1}, KinematicKalman),                           # any non-ideal sensor: causal
    ({"force": {"noise": 0.1}}, KinematicKalman),
    ({"encoder": {"counts_per_rev": 4096}}, KinematicKalman),
    ({"delay": 1, "acceleration": {"estimator": "ideal"}}, IdealAcceleration),  # asked for
    ({"acceleration": {"estimator": "finite_difference"}}, FiniteDifference),
])
def test_no_oracle_by_default_with_non_ideal_sensors(sensors, expect):
    from hybrid_impedance.experiment.build import build_case

    from .conftest import short_case

    case = short_case(PAPER, "without_nn", 0.1, sensors=sensors)
    est = build_case(case).controller(hi.NoCompensator(2)).acceleration
    assert type(est) is expect
    assert est.uses_truth == (expect is IdealAcceleration)


def test_the_causal_default_reads_no_truth_in_a_run():
    """With a delay and no acceleration section, ε is the Kalman filter's of the measurements."""
    from hybrid_impedance.experiment.run import run_case

    from .conftest import short_case

    default = run_case(short_case(PAPER, "without_nn", 0.3, sensors={"delay": 1})).result
    kalman = run_case(short_case(PAPER, "without_nn", 0.3, sensors={
        "delay": 1, "acceleration": {"estimator": "kalman"}})).result
    oracle = run_case(short_case(PAPER, "without_nn", 0.3, sensors={
        "delay": 1, "acceleration": {"estimator": "ideal"}})).result
    assert np.array_equal(default.eps, kalman.eps, equal_nan=True)
    assert not np.allclose(default.eps[:-1], oracle.eps[:-1])


def test_time_delay_estimation_estimates_with_the_cases_estimator():
    """q̈(t − L) goes through ε's estimator: the Kalman filter with a delay, the configured
    one, and with ideal sensors its own difference (bit for bit as before)."""
    from hybrid_impedance.control.compensators import TimeDelayEstimation
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.experiment.run import make_compensator, run_case

    from .conftest import short_case

    for sensors, expect in (({}, type(None)), ({"delay": 1}, KinematicKalman),
                            ({"acceleration": {"estimator": "filtered"}}, FilteredDifference)):
        case = short_case(PAPER, "without_nn", 0.2, sensors=sensors,
                          compensator={"type": "time_delay"})
        sc = build_case(case)
        comp, _, _ = make_compensator(case.compensator, sc.task.m, lambda: None, 0,
                                      sc.compensator_acceleration())
        assert type(comp.acceleration) is expect  # None: its own difference (ε's oracle's)
    case = short_case(PAPER, "without_nn", 0.5, compensator={"type": "time_delay"})
    ours = run_case(case).result
    plain = build_case(case).run(TimeDelayEstimation())  # its own finite difference
    assert np.array_equal(ours.tau, plain.tau) and np.array_equal(ours.f_e, plain.f_e)
