"""The Franka plant against franky-sim, through libfranka's real protocol (pylibfranka).

franky-sim runs in another process on loopback (``python -m
hybrid_impedance.plants.franka_sim``), with the experiment's table and its true
contact force logged. These tests FAIL (never skip) when pylibfranka or
franky-sim are missing: ``pip install 'hybrid-impedance[franka]'``.

They run one robot at a time (franky-sim's ports are fixed: TCP 1337); about
two minutes on a quiet 2-core machine.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hybrid_impedance.errors import ParameterError, SimulationFault, URDFError

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "fr3_wall.yaml"
# the table top under configs/fr3_wall.yaml's wall (the finger pads touch ~9 mm below the TCP)
TABLE = (0.5, 0.0, 0.44)
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _require_stack():
    """Fail, never skip, without the Franka stack."""
    missing = []
    for mod in ("pylibfranka", "franky_sim"):
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing:
        pytest.fail(f"{', '.join(missing)} not installed: pip install 'hybrid-impedance[franka]'")


class Server:
    """franky-sim with the table in a subprocess; the contact log in ``log``."""

    def __init__(self, log: Path):
        _require_stack()
        self.log = log
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hybrid_impedance.plants.franka_sim", "--point",
             *map(str, TABLE), "--normal", "0", "0", "1", "--log", str(log)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
        # The simulated robot stands in for a separate machine with its own clock: on a
        # machine of 2+ cores it gets the last core to itself, the controller the others
        # (see `press`), so that neither steals the other's 1 ms.
        cores = sorted(os.sched_getaffinity(0))
        if len(cores) > 1:
            os.sched_setaffinity(self.proc.pid, {cores[-1]})
        deadline = time.monotonic() + 90
        line = ""
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if line.startswith("ready") or self.proc.poll() is not None:
                break
        if not line.startswith("ready"):
            self.proc.kill()
            pytest.fail(f"franky-sim did not start: {self.proc.stderr.read()[-2000:]}")

    def stop(self) -> dict:
        """SIGTERM (the log is written), then the log."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        return dict(np.load(self.log)) if self.log.exists() else {}

    def read_log(self) -> dict:
        """The contact log as rewritten every second while the server runs."""
        time.sleep(1.5)
        return dict(np.load(self.log))

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait(10)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("franky") / "contact.npz")
    yield s
    s.stop()


@pytest.fixture(scope="module")
def press(server):
    """The cases of configs/fr3_wall.yaml on the simulated FR3 (with-NN trains on the first)."""
    from hybrid_impedance.experiment.franka import load_case, run_case

    cores = os.sched_getaffinity(0)
    if len(cores) > 1:  # the controller off the simulated robot's core (see Server)
        os.sched_setaffinity(0, set(sorted(cores)[:-1]))
    try:
        return _press_cases(load_case, run_case)
    finally:
        os.sched_setaffinity(0, cores)


def _press_cases(load_case, run_case) -> dict:
    out: dict = {}
    base = None
    for name in ("without_nn", "with_nn", "momentum_observer"):
        case, options = load_case(CONFIG, name)
        t = time.monotonic()
        run, plant = run_case(case, options, baseline=base)
        base = base if base is not None else run.result
        out[name] = (run, plant.record(), plant.timing(), time.monotonic() - t)
    return out


# ------------------------------------------------------------------ no robot needed


def test_options_are_checked():
    from hybrid_impedance.plants.franka_options import FrankaOptions

    for bad, key in (({"realtime": "always"}, "realtime"), ({"wrench": "sensor"}, "wrench"),
                     ({"lower_torque_thresholds": (1.0,) * 6}, "lower_torque_thresholds"),
                     ({"upper_force_thresholds": (1.0,) * 6}, "upper_force_thresholds"),
                     ({"max_missed": 0}, "max_missed"), ({"tau_margin": 1.5}, "tau_margin"),
                     ({"host": ""}, "host")):
        with pytest.raises(ParameterError) as e:
            FrankaOptions(**bad)
        assert e.value.key == key


def test_the_fr3_urdf_comes_from_the_installed_franky_sim():
    _require_stack()
    from hybrid_impedance.plants.franka import resolve_urdf

    assert resolve_urdf("franky-sim://fr3.urdf").is_file()
    with pytest.raises(URDFError, match="no assets/nope.urdf"):
        resolve_urdf("franky-sim://nope.urdf")


def test_enforce_without_real_time_is_one_line_before_anything_moves():
    _require_stack()
    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant, realtime_capable

    case, options = load_case(CONFIG, "without_nn", {"realtime": "enforce",
                                                     "host": "127.0.0.9"})
    capable, why = realtime_capable()
    plant = FrankaPlant(load_robot(case.robot), None, options)
    if capable:  # a PREEMPT_RT machine gets as far as the (absent) robot
        with pytest.raises(SimulationFault, match="connection_refused"):
            plant.connect()
        return
    with pytest.raises(ParameterError) as e:
        plant.connect()
    assert e.value.key == "realtime" and "\n" not in str(e.value) and why in str(e.value)
    assert plant.robot is None  # nothing was connected


def test_a_refused_connection_is_a_fault():
    _require_stack()
    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    case, options = load_case(CONFIG, "without_nn", {"host": "127.0.0.9"})
    plant = FrankaPlant(load_robot(case.robot), None, options)
    with pytest.raises(SimulationFault) as e:
        plant.reset(np.zeros(7), np.zeros(7))
    assert e.value.kind == "connection_refused" and e.value.exit_code == 3
    assert "127.0.0.9" in str(e.value)


# ------------------------------------------------------------------ against franky-sim


def test_the_arm_holds_still_under_gravity_compensation(server):
    """τ = g(q) of the unperturbed model: the plant sends τ − g = 0, the robot adds its own g."""
    import pinocchio as pin

    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    case, options = load_case(CONFIG, "without_nn")
    robot = load_robot(case.robot)
    est = robot.model
    data = est.createData()
    plant = FrankaPlant(robot, None, replace(options, tare_time=0.0))
    q0 = np.array([0.0, 0.0, 0.0, -1.571, 0.0, 1.571, 0.785])
    try:
        plant.reset(q0, np.zeros(7))
        for k in range(1000):
            m = plant.sense()
            if k == 0:
                start = m.q
            plant.advance(pin.computeGeneralizedGravity(est, data, m.q), 1e-3)
        end = m.q
    finally:
        plant.close()
    drift = np.abs(end - start).max()
    assert drift < 2e-3, f"the arm drifted {drift:.2e} rad in 1 s"


def test_the_fr3_presses_the_table_through_libfranka(press):
    import gc

    assert gc.isenabled()  # frozen and disabled while the arm was commanded, restored
    for name, (run, rec, timing, _) in press.items():
        assert run.result.completed, (name, run.result.fault)
        assert len(rec["t"]) == 3001 and rec["written"][:3000].all()  # the last: sensed only
        # robot ticks skipped between two reads (the first period also spans the
        # loop's set-up after plant.reset(): up to 4 ticks measured, load 0.7-4)
        skipped = np.round(np.diff(rec["t"]) * 1e3).astype(int) - 1
        assert rec["t"][1] <= 0.01 and skipped[1:].sum() <= 30, (name, skipped.sum())
        # the run's per-cycle timing is kept
        assert np.isfinite(rec["compute"][:3000]).all()
        assert timing["success_rate_min"] >= 0.99, (name, timing)
        # CI thresholds (a quiet machine; measured under a load of 1.3-7 on 2 shared
        # cores: compute p50 0.24-0.29 ms, 0-2 robot ticks missed in 3001)
        assert timing["compute_p50_ms"] < 0.5, (name, timing)
        assert timing["deadline_misses"] <= 30, (name, timing)


def test_the_observer_agrees_with_the_simulators_contact_force(server, press):
    from hybrid_impedance.plants.franka_sim import true_force

    log = server.read_log()
    for name, (_, rec, _, _) in press.items():
        f_true = true_force(rec, log)
        touching = np.flatnonzero(f_true > 0)
        assert len(touching), f"{name}: no contact"
        after = slice(touching[0] + 200, None)  # 0.2 s after first contact: past the impact
        rms = float(np.sqrt(np.nanmean((rec["f_n"][after] - f_true[after]) ** 2)))
        assert rms < 0.5, f"{name}: observer vs simulator normal force RMS {rms:.3f} N"


def test_the_network_and_an_observer_improve_the_force_error(press):
    none = press["without_nn"][0].metrics
    for name in ("with_nn", "momentum_observer"):
        comp = press[name][0].metrics
        assert comp["sse_fe"] * 2 <= none["sse_fe"], (name, none["sse_fe"], comp["sse_fe"])


# ------------------------------------------------------------------ faults


def test_a_crossed_limit_stops_the_arm_before_the_command_is_sent(server, press):
    from hybrid_impedance.experiment.franka import load_case, run_case

    # 8 % of Franka's torque limits: the with-NN run needs 10.8 % on fr3_joint6 (measured)
    # once the force passes about 7 N, and less than 7 % before
    case, options = load_case(CONFIG, "with_nn", {"tau_margin": 0.08})
    with pytest.raises(SimulationFault) as e:
        run_case(case, options, baseline=press["without_nn"][0].result)
    assert e.value.kind == "torque_limit" and e.value.exit_code == 3
    assert "not sent" in str(e.value) and "arm was sent a stop" in str(e.value)
    assert e.value.time > 0.5  # mid-run, not during the approach
    plant = e.value.plant
    assert plant.robot is None  # closed
    rec = plant.record()
    k = e.value.values["samples"]
    assert len(rec["t"]) == k and np.isfinite(rec["tau"]).all()
    # every command but the last was written, and none over the limit
    assert rec["written"][:-1].all() and not rec["written"][-1]
    limit = 0.08 * np.array([87] * 4 + [12] * 3)
    assert (np.abs(rec["tau_sent"][:-1]) <= limit).all()
    assert (np.abs(rec["tau_sent"][-1]) > limit).any()


def test_a_robot_in_reflex_mode_is_refused_before_anything_moves(monkeypatch):
    """franky-sim never enters Reflex: the robot is a stand-in here, libfranka's enum is real."""
    _require_stack()
    import pylibfranka as pf

    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    class InReflex:
        def __init__(self, host, cfg):
            pass

        def read_once(self):
            return type("S", (), {"robot_mode": pf.RobotMode.Reflex,
                                  "current_errors": "cartesian_reflex"})()

    monkeypatch.setattr(pf, "Robot", InReflex)
    case, options = load_case(CONFIG, "without_nn")
    plant = FrankaPlant(load_robot(case.robot), None, options)
    with pytest.raises(SimulationFault) as e:
        plant.reset(np.zeros(7), np.zeros(7))
    assert e.value.kind == "robot_reflex" and "mode Reflex" in str(e.value)
    assert "automatic_error_recovery" in str(e.value) and plant._ctl is None


@pytest.mark.parametrize("how", ["control_exception", "reflex_mode"])
def test_a_reflex_mid_run_stops_the_arm(server, how):
    """A reflex mid-run, as libfranka reports it: its ControlException, or a state out of Move."""
    import pylibfranka as pf

    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    case, options = load_case(CONFIG, "without_nn")
    robot = load_robot(case.robot)
    plant = FrankaPlant(robot, None, replace(options, tare_time=0.0))

    class Reflex:  # the real control session, which reports a reflex once at its 300th state
        def __init__(self, ctl):
            self.ctl, self.n = ctl, 0

        def readOnce(self):  # noqa: N802 (libfranka's name)
            self.n += 1
            state, period = self.ctl.readOnce()
            if self.n != 300:
                return state, period
            if how == "control_exception":
                raise pf.ControlException("libfranka: Motion aborted by reflex! "
                                          "[\"cartesian_reflex\"]")
            proxy = type("S", (), {"robot_mode": pf.RobotMode.Reflex, "last_motion_errors":
                                   "cartesian_reflex", "time": state.time})()
            return proxy, period

        def writeOnce(self, cmd):  # noqa: N802
            self.ctl.writeOnce(cmd)

    q0 = np.array([0.0, 0.0, 0.0, -1.571, 0.0, 1.571, 0.785])
    wrapper = None
    with pytest.raises(SimulationFault) as e:
        try:
            plant.reset(q0, np.zeros(7))
            plant._ctl = wrapper = Reflex(plant._ctl)
            for _ in range(1000):
                m = plant.sense()
                plant.advance(plant._g, 1e-3)  # τ = g: the plant sends zero
        finally:
            plant.close()
            if wrapper is not None:  # the session it holds keeps the connection open
                wrapper.ctl = None
    assert e.value.kind == "robot_reflex" and "arm was sent a stop" in str(e.value)
    assert "cartesian_reflex" in str(e.value) and e.value.values["samples"] == 299
    assert len(plant.record()["t"]) == 299  # the samples before the reflex
    del m


def test_the_watchdog_stops_the_run_after_missed_deadlines(server):
    from hybrid_impedance.experiment.franka import load_case, run_case

    # a 0.5 ms deadline: every 1 ms cycle misses it
    case, options = load_case(CONFIG, "without_nn", {"deadline": 5e-4, "max_missed": 20})
    with pytest.raises(SimulationFault) as e:
        run_case(case, options)
    assert e.value.kind == "deadline_missed" and "20 consecutive" in str(e.value)
    assert len(e.value.plant.record()["t"]) <= 21


def test_a_server_killed_mid_run_ends_the_run_cleanly(tmp_path, server):
    from hybrid_impedance.experiment.franka import load_case, run_case

    server.stop()  # the module's server frees the ports; this test kills its own
    own = Server(tmp_path / "contact.npz")
    case, options = load_case(CONFIG, "without_nn")

    class KillOnStart(logging.Handler):
        def emit(self, record):
            if record.getMessage().startswith("run started"):
                threading.Timer(1.0, own.kill).start()  # 1 s into the 3 s run

    log = logging.getLogger("hybrid_impedance.plants.franka")
    handler, level = KillOnStart(), log.level
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    t = time.monotonic()
    try:
        with pytest.raises(SimulationFault) as e:
            run_case(case, options)
    finally:
        log.removeHandler(handler)
        log.setLevel(level)
        own.kill()
    assert e.value.kind == "connection_lost", e.value
    assert e.value.exit_code == 3 and "was lost" in str(e.value)
    k = len(e.value.plant.record()["t"])
    assert 500 < k < 3001  # the samples so far are kept
    assert time.monotonic() - t < 60


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_arm_and_keeps_the_samples(tmp_path, sig):
    own = Server(tmp_path / "contact.npz")
    rec = tmp_path / "record.npz"
    try:
        p = subprocess.Popen([sys.executable, "-m", "hybrid_impedance.experiment.franka",
                              str(CONFIG), "--record", str(rec)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
        lines = []
        while True:
            line = p.stderr.readline()
            lines.append(line)
            if not line or line.startswith("run started"):
                break
        assert line.startswith("run started"), "".join(lines)
        time.sleep(1.0)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        assert p.returncode == 3, err
        name = signal.Signals(sig).name
        assert f"interrupted: {name} received" in err and "arm was sent a stop" in err
        samples = np.load(rec)["t"]
        assert 300 < len(samples) < 3001
        # the robot is idle again (the stop reached it) and takes a new client
        import pylibfranka as pf

        state = pf.Robot("127.0.0.1", pf.RealtimeConfig.kIgnore).read_once()
        assert state.robot_mode == pf.RobotMode.Idle
    finally:
        own.stop()
