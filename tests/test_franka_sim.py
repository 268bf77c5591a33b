"""The simulated FR3 that is not ideal: its torque sensor, and franky-sim's own gravity model.

The sensor model and the gravity models need franky-sim and MuJoCo (they FAIL,
never skip, without them: ``pip install 'hybrid-impedance[franka]'``); one
test starts the simulator (``python -m hybrid_impedance.cli.franka_sim``,
TCP 1337 as tests/test_franka.py) and reads ``tau_J`` at rest through
pylibfranka.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _require(*mods: str) -> None:
    missing = []
    for mod in mods:
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing:
        pytest.fail(f"{', '.join(missing)} not installed: pip install 'hybrid-impedance[franka]'")


def test_a_torque_sensor_names_the_bad_field():
    from hybrid_impedance.errors import ParameterError
    from hybrid_impedance.plants.franka_sim import FR3_SENSOR, TorqueSensor

    for bad, key in (({"noise": (0.1,) * 6}, "noise"), ({"noise": (-0.1,) + (0.0,) * 6}, "noise"),
                     ({"offset": (np.nan,) * 7}, "offset")):
        with pytest.raises(ParameterError) as e:
            TorqueSensor(**bad)
        assert e.value.key == key and "\n" not in str(e.value)
    assert TorqueSensor().ideal and not FR3_SENSOR.ideal


def test_the_command_refuses_a_bad_sensor_in_one_line():
    import subprocess

    p = subprocess.run([sys.executable, "-m", "hybrid_impedance.cli.franka_sim", "--point",
                        "0.5", "0", "0.4", "--tau-noise", "0.1", "0.2"], capture_output=True,
                       text=True, env=ENV, cwd=ROOT, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines()[-1].endswith(
        "error: noise: 7 finite values (N·m, one per joint), got (0.1, 0.2)")


def _fake_robot():
    """A stand-in of franky-sim's MujocoRobot: a fixed true state, MuJoCo's time in _data."""
    _require("franky_sim")
    from franky_sim.base_simulator import InnerRobotState

    true = tuple(float(v) for v in np.linspace(-2.0, 2.0, 7))
    robot = SimpleNamespace(_data=SimpleNamespace(time=0.0))
    robot._get_state = lambda: InnerRobotState(q=(0.0,) * 7, dq=(0.0,) * 7, tau_j=true)
    return robot, np.array(true)


def test_the_sensor_adds_its_offset_and_white_noise_once_per_step():
    from hybrid_impedance.plants.franka_sim import TorqueSensor, sensed_torque

    robot, true = _fake_robot()
    sigma = np.array([0.05] * 4 + [0.02] * 3)
    offset = np.array([0.3, -0.4, 0.2, 0.1, -0.1, 0.05, 0.0])
    sensed_torque(robot, TorqueSensor(tuple(sigma), tuple(offset), seed=3))
    n = 20_000
    e = np.empty((n, 7))
    for k in range(n):
        robot._data.time = k * 1e-3
        e[k] = np.asarray(robot._get_state().tau_j) - true
        if k < 5:  # every read within one physics step sees the same sample
            assert np.array_equal(np.asarray(robot._get_state().tau_j) - true, e[k])
    # mean within 4 standard errors of the offset, RMS of the rest within 3 % of σ
    assert np.all(np.abs(e.mean(axis=0) - offset) < 4 * sigma / np.sqrt(n))
    assert np.allclose(e.std(axis=0), sigma, rtol=0.03)
    # white: no correlation between consecutive samples (|ρ| < 4/√n)
    d = e - e.mean(axis=0)
    rho = (d[1:] * d[:-1]).mean(axis=0) / d.var(axis=0)
    assert np.all(np.abs(rho) < 4 / np.sqrt(n))
    # the same seed gives the same noise; an ideal sensor leaves the state alone
    again, _ = _fake_robot()
    sensed_torque(again, TorqueSensor(tuple(sigma), tuple(offset), seed=3))
    again._data.time = 0.0
    assert np.allclose(np.asarray(again._get_state().tau_j) - true, e[0])
    ideal, _ = _fake_robot()
    original = ideal._get_state
    sensed_torque(ideal, TorqueSensor())
    assert ideal._get_state is original


def test_mujocos_gravity_is_the_gradient_of_its_potential_energy():
    """g(q) = ∂V/∂q: MuJoCo's qfrc_bias at rest against finite differences of mj_energyPos."""
    _require("franky_sim", "mujoco")
    import mujoco

    from hybrid_impedance.plants.franka_sim import gravity_models

    q = np.array([0.3, -0.5, 0.4, -2.0, 0.6, 1.8, -0.3])
    g = gravity_models(q[None]).mujoco[0]
    import franky_sim

    assets = Path(franky_sim.__file__).parent / "assets"
    xml = (assets / "fr3.xml").read_text().replace('meshdir="assets"',
                                                  f'meshdir="{assets / "meshes"}"')
    m = mujoco.MjModel.from_xml_string(xml)
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)
    adr = [m.jnt_qposadr[m.joint(f"fr3_joint{i}").id] for i in range(1, 8)]
    fingers = [m.jnt_qposadr[m.joint(f"finger_joint{i}").id] for i in (1, 2)]

    def V(qq):
        d.qpos[:] = 0.0
        d.qpos[adr] = qq
        d.qpos[fingers] = 0.02
        mujoco.mj_forward(m, d)
        return d.energy[0]

    h = 1e-6
    fd = np.array([(V(q + h * e) - V(q - h * e)) / (2 * h) for e in np.eye(7)])
    assert np.allclose(g, fd, atol=1e-5), (g, fd)


def test_franky_sims_gravity_model_is_close_to_but_not_the_physics_it_simulates():
    """The numbers docs/robots.md gives ('A simulator that is not ideal'), 500 postures."""
    _require("franky_sim", "mujoco")
    from hybrid_impedance.plants.franka_options import FR3_Q_MAX, FR3_Q_MIN
    from hybrid_impedance.plants.franka_sim import gravity_models

    lo, hi = np.array(FR3_Q_MIN), np.array(FR3_Q_MAX)
    q = lo + (hi - lo) * (0.1 + 0.8 * np.random.default_rng(0).random((500, 7)))
    g = gravity_models(q)
    err = np.abs(g.franky - g.mujoco).max(axis=0)
    assert err[0] < 1e-9                          # joint 1's axis is vertical: no gravity
    assert 0.15 < err.max() < 0.5, err            # N·m: a tenth-of-a-N·m model error
    assert np.abs(g.mujoco).max() > 30            # against gravity torques of tens of N·m


def test_tau_j_at_rest_is_mujocos_gravity_plus_the_sensors_offset(tmp_path):
    """franky-sim holds the arm still: the link-side τ_J is g(q) + b, its spread the noise's."""
    _require("franky_sim", "pylibfranka", "mujoco")
    import pylibfranka as pf

    from hybrid_impedance.plants.franka_sim import FR3_SENSOR, gravity_models

    proc = subprocess.Popen(
        [sys.executable, "-m", "hybrid_impedance.cli.franka_sim", "--point", "0.5", "0",
         "0.05", "--sensor", "fr3", "--log", str(tmp_path / "c.npz")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
    try:
        deadline, line = time.monotonic() + 90, ""
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if line.startswith("ready") or proc.poll() is not None:
                break
        assert line.startswith("ready"), proc.stderr.read()[-2000:]
        # the first free loopback address franky-sim found (another may hold 127.0.0.1)
        robot = pf.Robot(line.split()[1], pf.RealtimeConfig.kIgnore)
        time.sleep(0.5)  # the hold settles
        tau, q = [], []
        for _ in range(400):
            s = robot.read_once()
            tau.append(s.tau_J)
            q.append(s.q)
            time.sleep(1e-3)
        del robot
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
    tau, q = np.array(tau), np.array(q)
    assert np.ptp(q, axis=0).max() < 1e-4        # at rest
    g = gravity_models(q.mean(axis=0)[None]).mujoco[0]
    sigma = np.array(FR3_SENSOR.noise)
    # reads may repeat a physics step's sample: the mean is within 6 σ/√(n/2)
    assert np.all(np.abs(tau.mean(axis=0) - g - FR3_SENSOR.offset) < 6 * sigma / np.sqrt(200))
    assert np.allclose(tau.std(axis=0), sigma, rtol=0.25), tau.std(axis=0)
