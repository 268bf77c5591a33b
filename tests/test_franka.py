"""The Franka plant against franky-sim, through libfranka's real protocol (pylibfranka).

franky-sim runs in another process on loopback (``python -m
hybrid_impedance.cli.franka_sim``), with the experiment's table and its true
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
HIC_RUN = (sys.executable, "-c", "import sys; from hybrid_impedance.cli.run import main; "
           "sys.exit(main(sys.argv[1:]))")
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
    """franky-sim with the table in a subprocess; the contact log in ``log``.

    It binds the first free loopback address (127.0.0.1, else .2, ...: another
    franky-sim on this machine keeps its own); ``host`` is the one it took.
    """

    def __init__(self, log: Path, q0=None):
        _require_stack()
        self.log = log
        extra = [] if q0 is None else ["--q0", *map(str, q0)]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hybrid_impedance.cli.franka_sim", "--point",
             *map(str, TABLE), "--normal", "0", "0", "1", "--log", str(log), *extra],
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
        self.host = line.split()[1]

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
        return _press_cases(load_case, run_case, server.host)
    finally:
        os.sched_setaffinity(0, cores)


def _press_cases(load_case, run_case, host) -> dict:
    """Every case of configs/fr3_wall.yaml, in one process (the network fits on our own plant)."""
    out: dict = {}
    for name in ("without_nn", "with_nn", "momentum_observer"):
        case, options = load_case(CONFIG, name, {"host": host})
        t = time.monotonic()
        run, plant = run_case(case, options)
        out[name] = (run, plant.record(), plant.timing(), time.monotonic() - t, plant)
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
        plant.reset(np.array(case.task.seed_posture), np.zeros(7))
    assert e.value.kind == "connection_refused" and e.value.exit_code == 3
    assert "127.0.0.9" in str(e.value)


# ------------------------------------------------------------------ against franky-sim


def test_the_arm_holds_still_under_gravity_compensation(server):
    """τ = g(q) of the unperturbed model: the plant sends τ − g = 0, the robot adds its own g."""
    import pinocchio as pin

    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    case, options = load_case(CONFIG, "without_nn", {"host": server.host})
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
    for name, (run, rec, timing, _, _) in press.items():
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
    for name, (_, rec, _, _, _) in press.items():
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

    # 9 % of Franka's torque limits: the momentum observer's run needs 11 % on fr3_joint6
    # near 2.5 s, and less than 3 % before 0.5 s; the approach move 6 % on fr3_joint5 (measured)
    case, options = load_case(CONFIG, "momentum_observer", {"tau_margin": 0.09,
                                                            "host": server.host})
    with pytest.raises(SimulationFault) as e:
        run_case(case, options)
    assert e.value.kind == "torque_limit" and e.value.exit_code == 3, e.value
    assert len(e.value.plant.record()["t"]) > 500, e.value  # mid-run, not during the approach
    assert "not sent" in str(e.value) and "arm was sent a stop" in str(e.value)
    assert e.value.time > 0.5  # mid-run, not during the approach
    plant = e.value.plant
    assert plant.robot is None  # closed
    rec = plant.record()
    k = e.value.values["samples"]
    assert len(rec["t"]) == k and np.isfinite(rec["tau"]).all()
    # every command but the last was written, and none over the limit
    assert rec["written"][:-1].all() and not rec["written"][-1]
    limit = 0.09 * np.array([87] * 4 + [12] * 3)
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

    from hybrid_impedance.plants.franka import RobotAnswer, connection

    monkeypatch.setattr(pf, "Robot", InReflex)
    monkeypatch.setattr(connection, "probe", lambda host, timeout, interrupted: RobotAnswer(
        "Reflex", np.zeros(7), 0.0))
    case, options = load_case(CONFIG, "without_nn", {"host": "127.0.0.9"})
    plant = FrankaPlant(load_robot(case.robot), None, options)
    with pytest.raises(SimulationFault) as e:
        plant.reset(np.array(case.task.seed_posture), np.zeros(7))
    assert e.value.kind == "robot_reflex" and "mode Reflex" in str(e.value)
    assert "automatic_error_recovery" in str(e.value) and plant._ctl is None


@pytest.mark.parametrize("how", ["control_exception", "reflex_mode"])
def test_a_reflex_mid_run_stops_the_arm(server, how):
    """A reflex mid-run, as libfranka reports it: its ControlException, or a state out of Move."""
    import pylibfranka as pf

    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    case, options = load_case(CONFIG, "without_nn", {"host": server.host})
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
    case, options = load_case(CONFIG, "without_nn", {"deadline": 5e-4, "max_missed": 20,
                                                     "host": server.host})
    with pytest.raises(SimulationFault) as e:
        run_case(case, options)
    assert e.value.kind == "deadline_missed" and "20 consecutive" in str(e.value)
    assert len(e.value.plant.record()["t"]) <= 21


def test_a_server_killed_mid_run_ends_the_run_cleanly(tmp_path):
    from hybrid_impedance.experiment.franka import load_case, run_case

    own = Server(tmp_path / "contact.npz")  # on the next free address: this test kills it
    case, options = load_case(CONFIG, "without_nn", {"host": own.host})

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


# ------------------------------------------------------------------ never hang, always stop


def _held(host: str):
    """A client that holds the simulator (it serves one): the next connect would wait forever."""
    import pylibfranka as pf

    return pf.Robot(host, pf.RealtimeConfig.kIgnore)


def _franka_route(host: str, rec: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hybrid_impedance.cli.franka",
                             str(CONFIG), "--host", host, "--record", str(rec), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            cwd=ROOT)


def _wait_for(p: subprocess.Popen, prefix: str) -> list[str]:
    lines = []
    while True:
        line = p.stderr.readline()
        lines.append(line)
        if not line or line.startswith(prefix):
            break
    assert line.startswith(prefix), "".join(lines)
    return lines


@pytest.mark.parametrize("phase", ["connect", "move", "run"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_arm_within_2_s(server, tmp_path, sig, phase):
    """SIGINT/SIGTERM while libfranka's connect waits, during the approach move, mid-run."""
    rec = tmp_path / "record.npz"
    holder = _held(server.host) if phase == "connect" else None
    try:
        p = _franka_route(server.host, rec)
        _wait_for(p, {"connect": "connecting to the robot", "move": "moving to the start",
                      "run": "run started"}[phase])
        time.sleep({"connect": 1.0, "move": 0.3, "run": 1.0}[phase])
        t = time.monotonic()
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
        took = time.monotonic() - t
    finally:
        del holder
    name = signal.Signals(sig).name
    assert p.returncode == 3, err
    assert took < 2.0, f"{took:.2f} s from {name} to the exit"
    assert f"interrupted: {name} received" in err, err
    if phase != "connect":
        assert "arm was sent a stop" in err
        samples = np.load(rec)["t"]
        # mid-run: some samples, not all (how many a 1 s sleep sees depends on the load:
        # fewer than 300 once at a load of 12)
        assert (0 < len(samples) < 3001) if phase == "run" else len(samples) == 0
    # the robot is idle again (the stop reached it) and takes a new client
    import pylibfranka as pf

    state = _held(server.host).read_once()
    assert state.robot_mode == pf.RobotMode.Idle


def test_a_robot_that_does_not_answer_is_one_line_within_10_s(server):
    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    case, options = load_case(CONFIG, "without_nn", {"host": server.host})
    plant = FrankaPlant(load_robot(case.robot), None, options)
    holder = _held(server.host)
    t = time.monotonic()
    try:
        with pytest.raises(SimulationFault) as e:
            plant.reset(np.array(case.task.seed_posture), np.zeros(7))
    finally:
        del holder
    assert time.monotonic() - t < 10.0
    msg = str(e.value)
    assert e.value.kind == "no_answer" and e.value.exit_code == 3 and "\n" not in msg
    assert server.host in msg and "FCI" in msg and "restart" in msg
    assert plant.robot is None


def test_hic_run_runs_every_case_and_writes_each_before_the_next(server, tmp_path):
    """hic-run closes each case's robot connection: the second case does not wait forever."""
    cfg = tmp_path / "fr3.yaml"
    cfg.write_text(CONFIG.read_text().replace("host: 127.0.0.1", f"host: {server.host}"))
    out = tmp_path / "run"
    seen: list[set] = []
    p = subprocess.Popen([*HIC_RUN, str(cfg),
                          "--no-figures", "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
    for line in p.stdout:  # at each case's start, what the partial folder holds
        if line.startswith("running case"):
            partial = out.with_name("run.partial")
            seen.append({f.name for f in partial.iterdir()} if partial.exists() else set())
    p.wait(timeout=300)
    assert p.returncode == 0, p.stderr.read()
    import json

    metrics = json.loads((out / "metrics.json").read_text())
    cases = ("without_nn", "with_nn", "momentum_observer")
    assert metrics["completed"] is True and set(metrics["cases"]) == set(cases)
    for c in cases:
        assert len(np.load(out / f"{c}_plant.npz")["t"]) == 3001
    # every finished case was on disk before the next one started
    assert {"without_nn.csv", "without_nn_plant.npz"} <= seen[1]
    assert {"with_nn.csv", "with_nn_plant.npz"} <= seen[2]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_hic_run_stopped_by_a_signal_mid_run_keeps_the_samples(server, tmp_path, sig):
    cfg = tmp_path / "fr3.yaml"
    cfg.write_text(CONFIG.read_text().replace("host: 127.0.0.1", f"host: {server.host}"))
    out = tmp_path / "run"
    p = subprocess.Popen([*HIC_RUN, str(cfg), "--no-figures", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                         cwd=ROOT)
    _wait_for(p, "run started")  # hic-run shows a robot plant's log
    time.sleep(1.0)
    t = time.monotonic()
    p.send_signal(sig)
    _, err = p.communicate(timeout=30)
    took = time.monotonic() - t
    assert p.returncode == 3, err
    assert took < 2.0, f"{took:.2f} s from the signal to the exit"
    errors = [line for line in err.splitlines() if line.startswith("hic-run: error")]
    assert len(errors) == 1 and "interrupted" in errors[0], err
    import json

    assert out.exists(), err

    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics["cases"]) == ["without_nn"]  # the experiment ended there
    samples = np.load(out / "without_nn_plant.npz")["t"]
    assert 0 < len(samples) < 3001  # mid-run


def test_a_start_posture_out_of_range_says_to_restart_the_simulator(tmp_path):
    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    # joint 4 at -0.1 rad: past its upper limit -0.1518 (a killed run's leftover)
    own = Server(tmp_path / "contact.npz", q0=[0.0, 0.0, 0.0, -0.1, 0.0, 1.571, 0.785])
    try:
        case, options = load_case(CONFIG, "without_nn", {"host": own.host})
        plant = FrankaPlant(load_robot(case.robot), None, options)
        with pytest.raises(SimulationFault) as e:
            plant.reset(np.array(case.task.seed_posture), np.zeros(7))
    finally:
        own.stop()
    assert e.value.kind == "position_limit" and "fr3_joint4" in str(e.value)
    assert "restart it" in str(e.value) and "guiding" in str(e.value)
    assert plant.robot is None


# ------------------------------------------------------------------ torque that never jumps


def test_the_rate_limiter_is_libfrankas_limit_rate():
    """A step: each sample moves at most τ̇_max Δt; it arrives after ceil(step / (τ̇_max Δt))."""
    from hybrid_impedance.plants.franka_options import FR3_TAU_RATE_MAX
    from hybrid_impedance.plants.franka_shaping import TorqueShaper, limit_rate

    rate = np.asarray(FR3_TAU_RATE_MAX)
    step = np.array([5.0, -5.0, 0.5, 0.0, 2.25, -1.0, 10.0])
    shaper = TorqueShaper(handover=0.0)
    shaper.reset(np.zeros(7))
    out = np.array([shaper(step) for _ in range(20)])
    sent = np.vstack([np.zeros(7), out])
    assert (np.abs(np.diff(sent, axis=0)) <= rate * 1e-3 + 1e-12).all()
    assert np.allclose(out[-1], step)  # it arrives
    k = np.ceil(np.abs(step) / (rate * 1e-3) - 1e-9).astype(int)  # samples to arrive
    for j in np.flatnonzero(k):
        assert abs(out[k[j] - 1, j] - step[j]) < 1e-12  # there at sample k ...
        if k[j] > 1:  # ... not one before (kMaxTorqueRate is 1000 - 1e-3: 5 N·m takes 6)
            assert abs(out[k[j] - 2, j] - step[j]) > 1e-7
    # libfranka's closed form: last + clip(Δ/dt, ±rate)·dt
    last = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    want = np.array([1.2, 0.0, 3.0005, 4.0, 5.999, 6.0, 7.0])
    got = limit_rate(want, last, rate)
    assert np.allclose(got, [1.2, 2.0 - 0.999999, 3.0005, 4.0, 5.999, 6.0, 7.0])


def test_the_lowpass_and_the_handover_blend():
    from hybrid_impedance.plants.franka_shaping import TorqueShaper, blend_weight, lowpass

    # libfranka's filter: y_k = a x + (1 - a) y_{k-1}; a unit step reaches 1 - (1 - a)^k
    a = 1e-3 / (1e-3 + 1.0 / (2 * np.pi * 100.0))
    y = np.zeros(1)
    for _ in range(10):
        y = lowpass(np.ones(1), y, 100.0)
    assert np.isclose(y[0], 1 - (1 - a) ** 10)
    assert np.array_equal(lowpass(np.ones(1), np.zeros(1), 1000.0), np.ones(1))  # off
    # the blend: C¹ (zero slope at both ends), 1/2 at the middle
    h = 1e-6
    assert blend_weight(0.0, 0.1) == 0 and blend_weight(0.1, 0.1) == 1
    assert np.isclose(blend_weight(0.05, 0.1), 0.5)
    assert abs(blend_weight(h, 0.1)) < 1e-9 and abs(1 - blend_weight(0.1 - h, 0.1)) < 1e-9
    shaper = TorqueShaper(rate_limit=False, handover=0.1)
    hold, ctrl = np.full(7, 2.0), np.full(7, -2.0)
    assert np.allclose(shaper(ctrl, hold, 0.05), 0.0) and np.allclose(shaper(ctrl, hold, 0.2),
                                                                       ctrl)


def test_a_step_in_the_commanded_torque_is_rate_limited_on_the_robot(server):
    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka import FrankaPlant

    case, options = load_case(CONFIG, "without_nn", {"host": server.host, "tare_time": 0.0})
    plant = FrankaPlant(load_robot(case.robot), None, options)
    step = np.array([4.0, -4.0, 1.0, 1.0, 0.0, 0.0, 0.0])  # the wrist's inertia is small
    try:
        plant.reset(np.array(case.task.seed_posture), np.zeros(7))
        for k in range(600):
            plant.sense()
            on = 200 <= k < 400  # a step up at 0.2 s, down at 0.4 s
            plant.advance(plant._g + (step if on else 0.0), 1e-3)
    finally:
        plant.close()
    rec = plant.record()
    rate = np.abs(np.diff(rec["tau_sent"], axis=0)) / 1e-3
    assert rate.max() <= 1000.0 + 1e-6, rate.max()
    # the command jumped by 4 N·m (4000 N·m/s over one sample); sent: 4 samples at the limit
    # (4 × 0.999999 N·m), the 5th within it
    assert np.abs(np.diff(rec["tau_cmd"][150:450], axis=0)).max() >= 3.99
    assert rec["rate_limited"][200:204].all() and rec["rate_limited"][400:404].all()
    assert rec["rate_limited"].sum() == 8  # up and down, 4 each: nothing else was limited
    assert np.allclose(rec["tau_sent"][210:400], step, atol=1e-9)
    assert plant.timing()["rate_limited_samples"] == 8


# ------------------------------------------------------------------ gravity, envelope, learning


def test_franky_sims_zero_gravity_is_detected(press, caplog):
    for name, (*_, plant) in press.items():
        assert plant.gravity_source == "nominal", name  # libfranka's model returns zeros there


def test_the_envelope_comes_from_the_task():
    _require_stack()
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.experiment.franka import load_case

    case, _ = load_case(CONFIG, "without_nn")
    sc = build_case(case)
    sc.plant.bind_task(sc)
    e = sc.plant.envelope
    assert e.max_contact_force == 1.5 * np.abs(sc.reference.f_d).max() + 5.0
    assert np.isclose(e.max_contact_force, 20.0)  # the force target ends at 10 N
    assert all(a < b for a, b in zip(e.lower_force, e.upper_force, strict=True))
    assert all(a < b for a, b in zip(e.lower_torque, e.upper_torque, strict=True))
    assert min(e.lower_force[:3]) >= e.max_contact_force + 5.0
    # pressing at the ceiling does not reach the joints' lower thresholds at the start posture
    J = sc.plant.nominal.tool_jacobian(sc.q0)
    assert (np.abs(J[:3].T @ [0, 0, e.max_contact_force]) < np.array(e.lower_torque)).all()
    # the approach bound: v √(k m_n) = the upper force threshold, k = Ke1 + Ke2
    M = sc.plant.nominal.mass_matrix(sc.q0)
    n = np.array([0.0, 0.0, 1.0])
    m_n = 1 / (n @ J[:3] @ np.linalg.inv(M) @ J[:3].T @ n)
    assert np.isclose(e.approach_speed * np.sqrt(2e4 * m_n), min(e.upper_force[:3]))
    # the box holds the reference path with 0.1 m around it
    p = sc.reference.p
    assert np.allclose(e.box_min, p.min(axis=0) - 0.1) and np.allclose(e.box_max,
                                                                       p.max(axis=0) + 0.1)


def test_the_unbounded_learning_rule_is_refused_on_the_robot(tmp_path):
    _require_stack()
    cfg = tmp_path / "fr3.yaml"
    text = CONFIG.read_text()
    cut = text.index("      learning:")
    cfg.write_text(text[:cut] + text[text.index("  momentum_observer:"):])  # backprop
    p = subprocess.run([*HIC_RUN, str(cfg),
                        "--no-figures", "--out", str(tmp_path / "run")], capture_output=True,
                       text=True, env=ENV, cwd=ROOT, timeout=120)
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "compensator.learning.rule" in err[0]
    assert "plant.franka.allow_unbounded_learning" in err[0]
    assert not (tmp_path / "run").exists()
    allowed = tmp_path / "allowed.yaml"
    allowed.write_text(cfg.read_text().replace("    wrench: observer",
                                               "    wrench: observer\n"
                                               "    allow_unbounded_learning: true"))
    from hybrid_impedance.experiment import prepare_experiment
    from hybrid_impedance.schema.config import load_config

    assert set(prepare_experiment(load_config(allowed))) == {"without_nn", "with_nn",
                                                            "momentum_observer"}


def test_a_reference_that_approaches_too_fast_is_refused(tmp_path):
    """The approach bound applies to the task itself: a faster reference is bad input."""
    _require_stack()
    cfg = tmp_path / "fr3.yaml"
    text = CONFIG.read_text().replace("      position: [0.5, 0.07, 0.45]",
                                      "      position: [0.5, 0.07, 0.40]")  # 5 cm down in 3 s
    cfg.write_text(text.replace("    wrench: observer",
                                "    wrench: observer\n    approach_speed: 0.01"))
    p = subprocess.run([*HIC_RUN, str(cfg), "--no-figures", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=120)
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "plant.franka.approach_speed" in err[0], err
    assert "0.01 m/s" in err[0]


def test_the_network_never_rehearses_on_the_robot():
    """A robot's plant (``real_robot``) runs a network case once; the fit is our own plant's."""
    from hybrid_impedance.experiment.franka import _Offline
    from hybrid_impedance.experiment.run import run_case
    from hybrid_impedance.plants import make_plant
    from hybrid_impedance.schema import PlantChoice
    from hybrid_impedance.schema.config import load_config

    resets: list[int] = []

    class RobotLike(_Offline):  # our plant, dressed as a robot's
        real_robot = True
        unbounded_learning_allowed = True  # the paper's config: its rule

        def bind_task(self, scenario):
            pass

        def reset(self, q0, dq0):
            resets.append(1)
            super().reset(q0, dq0)

    case = load_config(ROOT / "configs" / "paper.yaml").cases["with_nn"]
    robot = run_case(case.model_copy(update={"plant": PlantChoice(
        engine=lambda r, f, w, dt: RobotLike(make_plant("pinocchio", r, f, w, dt)))}))
    assert len(resets) == 1  # the compensated run only: no uncompensated rehearsal on it
    # the off-line fit is the one our own plant's uncompensated run gives
    ours = run_case(case)
    for a, b in zip((robot.weights_initial.W1, robot.weights_initial.W2),
                    (ours.weights_initial.W1, ours.weights_initial.W2), strict=True):
        assert np.array_equal(a, b)
    assert robot.training_losses == ours.training_losses


@pytest.mark.parametrize("kind", ["contact_force", "workspace"])
def test_the_envelope_stops_the_run_smoothly(server, kind):
    from hybrid_impedance.experiment.franka import load_case, run_case

    over = {"contact_force": {"max_contact_force": 4.0},   # the target passes 4 N mid-run
            "workspace": {"workspace_min": (0.3, -0.2, 0.3),
                          "workspace_max": (0.7, 0.02, 0.6)}}[kind]  # the path ends at y 0.07
    case, options = load_case(CONFIG, "momentum_observer", {"host": server.host, **over})
    with pytest.raises(SimulationFault) as e:
        run_case(case, options)
    assert e.value.kind == kind and e.value.exit_code == 3
    assert "arm was sent a stop" in str(e.value) and e.value.time > 0.3
    plant = e.value.plant
    rec = plant.record()
    assert 300 < len(rec["t"]) < 3001 and plant.robot is None
    # every command the run sent was rate-limited: none jumped
    assert (np.abs(np.diff(rec["tau_sent"][:-1], axis=0)) <= 1.0 + 1e-9).all()


# ------------------------------------------------------------------ shadow mode


def test_shadow_mode_holds_the_arm_and_sends_no_torque(server):
    from hybrid_impedance.experiment.franka import load_case, run_case

    # without a compensator: an observer's or a network's correction has no effect on a
    # held arm, so it winds up (measured: the momentum observer's case diverged at 1.6 s)
    case, options = load_case(CONFIG, "without_nn", {"host": server.host, "mode": "shadow"})
    run, plant = run_case(case, options)
    rec = plant.record()
    assert run.result.completed and len(rec["t"]) == 3001  # every cycle recorded
    assert not rec["written"].any()  # no torque was sent
    assert np.isfinite(rec["tau"][:3000]).all() and np.isfinite(rec["tau_sent"][:3000]).all()
    assert np.abs(rec["tau"][:3000]).max() > 1.0  # the controller did compute torques
    # held where libfranka's joint impedance settled: within 1 mrad over the run (measured
    # 0.30 mrad); its static error against the commanded hold is the simulator's (1.7 mrad
    # on fr3_joint7, measured)
    drift = np.abs(rec["q"] - rec["q"][0]).max()
    assert drift < 1e-3, f"the held joints moved {drift:.2e} rad"
    assert np.abs(rec["q"] - np.asarray(plant._hold)).max() < 5e-3
    assert plant.timing()["shadow"] == 1.0


# ------------------------------------------------------------------ the wrench frame


def test_the_robots_wrench_is_moved_from_k_to_the_tool():
    """A synthetic state: a force at a known point, K and the tool elsewhere."""
    from hybrid_impedance.plants.franka import pose_matrix, wrench_at_tool

    rng = np.random.default_rng(3)
    f = rng.normal(size=3)
    x = rng.normal(size=3)  # where the force acts (base frame)
    p_K, p_tool = rng.normal(size=3), rng.normal(size=3)
    O_F_K = np.r_[f, np.cross(x - p_K, f)]  # Franka's: the moment about K
    w = wrench_at_tool(O_F_K, p_K, p_tool)
    assert np.allclose(w, np.r_[f, np.cross(x - p_tool, f)])
    # libfranka poses are column-major 4x4: the translation is elements 12-14
    T = np.eye(4)
    T[:3, 3] = p_K
    assert np.allclose(pose_matrix(T.T.ravel())[:3, 3], p_K)
    # a force through the tool point has no moment there, whatever K is
    assert np.allclose(wrench_at_tool(np.r_[f, np.cross(p_tool - p_K, f)], p_K, p_tool)[3:],
                       0.0)
