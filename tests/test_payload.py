"""An unmodelled payload fixed to the tool mid-run (issue 19's ``payload`` scenario).

Each plant's dynamics with the payload against an independent computation
(``aba`` on a model built with the payload, the gravity closed form, the other
engine), the loop's attach sample and event, ``reset`` detaching it, the
closed loop on both engines, and bad input as one line naming its key.
"""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import yaml

from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.errors import ConfigError, HybridImpedanceError, ParameterError
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.plants import MujocoOptions, PinocchioPlant, Plant
from hybrid_impedance.plants.environments import FreeSpace
from hybrid_impedance.plants.mujoco import MujocoPlant
from hybrid_impedance.robot import Friction
from hybrid_impedance.schema import Case
from hybrid_impedance.simulation import ScheduledPayload

from .conftest import CONFIGS, PAPER, short_case

G = np.array([0.0, 0.0, -9.81])
# a payload with an offset centre of mass and a rotational inertia (principal moments
# along the tool axes): every term of its spatial inertia counts
MASS, COM, INERTIA = 2.7, np.array([0.03, -0.02, 0.05]), np.diag([0.012, 0.02, 0.015])


def _free_plant(robot, **kw):
    return PinocchioPlant(robot, Friction.none(robot.n), FreeSpace(), **kw)


def _with_payload_appended(robot, mass, com, inertia):
    """An independent model: the payload a body of its own, appended at the tool placement."""
    model = robot.model.copy()
    frame = model.frames[robot.tool_id]
    model.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, com, inertia), frame.placement)
    return model


@pytest.mark.parametrize("arm_name", ["puma", "ur5"])
def test_pinocchio_plant_with_payload_is_aba_on_a_model_built_with_it(arm_name, request, rng):
    robot = request.getfixturevalue(arm_name)
    before = [pin.Inertia(I) for I in robot.model.inertias]
    plant = _free_plant(robot)
    reference = _with_payload_appended(robot, MASS, COM, INERTIA)
    data = reference.createData()
    plant.attach_payload(MASS, COM, INERTIA)
    for _ in range(3):
        q, dq = rng.uniform(-2, 2, robot.n), rng.uniform(-1, 1, robot.n)
        tau = rng.uniform(-20, 20, robot.n)
        ddq = plant.derivative(np.concatenate([q, dq]), tau)[robot.n:2 * robot.n]
        expected = pin.aba(reference, data, q, dq, tau)
        assert np.allclose(ddq, expected, rtol=1e-10, atol=1e-10)
        # and the payload changes it: the check above is not of an unloaded arm
        plain = pin.aba(robot.model, robot.data, q, dq, tau)
        assert np.max(np.abs(plain - expected)) > 1e-3
    # the arm the builder's cache shares is never touched: the plant has its own copy
    assert all(a == b for a, b in zip(robot.model.inertias, before))
    assert plant.robot.model is not robot.model
    plant.reset(np.zeros(robot.n), np.zeros(robot.n))  # detached
    assert all(a == b for a, b in zip(plant.robot.model.inertias, before))


def test_extra_gravity_torque_is_the_payload_weight_through_its_com_jacobian(puma):
    """At rest, −J_linᵀ(m g) at the payload's centre of mass holds the payload (τ = g(q) + Δg)."""
    plant = _free_plant(puma)
    q = np.array([-0.9, 1.7])
    g0 = pin.computeGeneralizedGravity(puma.model, puma.data, q).copy()
    pin.framesForwardKinematics(puma.model, puma.data, q)
    R = puma.data.oMf[puma.tool_id].rotation
    J = pin.computeFrameJacobian(puma.model, puma.data, q, puma.tool_id,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    r = R @ COM  # tool origin → payload com, world axes
    J_com = J[:3] - pin.skew(r) @ J[3:]  # the velocity of the com point
    dg = -J_com.T @ (MASS * G)
    assert np.all(np.abs(dg) > 1.0)  # N·m: a term that counts on both joints
    plant.attach_payload(MASS, COM, INERTIA)
    y = np.concatenate([q, np.zeros(2)])
    assert np.allclose(plant.derivative(y, g0 + dg)[2:], 0.0, atol=1e-10)
    assert not np.allclose(plant.derivative(y, g0)[2:], 0.0, atol=1e-3)
    model = plant.robot.model
    g1 = pin.computeGeneralizedGravity(model, model.createData(), q)
    assert np.allclose(g1 - g0, dg, rtol=1e-12, atol=1e-12)


def _open_loop(plant, q0, torques, k_attach, dt=1e-3):
    """q (N + 1, n) under a torque profile (N, n), the payload attached before sample k_attach."""
    plant.reset(q0, np.zeros(len(q0)))
    out = []
    for k, tau in enumerate(torques):
        if k == k_attach:
            plant.attach_payload(MASS, COM, INERTIA)
        out.append(plant.sense().q.copy())
        plant.advance(tau, dt)
    out.append(plant.sense().q.copy())
    return np.array(out)


@pytest.mark.parametrize("arm_name", ["puma", "ur5"])
def test_mujoco_and_pinocchio_agree_after_a_mid_run_payload(arm_name, request):
    """RK4 at 0.25 ms in both engines, free space: a gravity hold plus a swing, 1 s.

    Measured: 1.2e-15 rad (puma) and 3.7e-14 rad (ur5) apart with the payload on
    from 0.4 s, where the unloaded arm under the same torques ends 2.4 rad (puma),
    1.8 rad (ur5) away. The bound, 1e-11 rad, is 250 times the larger: two
    implementations of one rigid-body model under one integrator agree to
    rounding (docs/engines.md: 1.4e-14 rad without a payload), so anything
    above it is a payload placed or recomputed wrongly (its com 1 mm off moves
    the puma by 1.2e-3 rad here).
    """
    robot = request.getfixturevalue(arm_name)
    n, dt, N = robot.n, 1e-3, 1000
    q0 = np.linspace(-0.8, 1.2, n)
    g = pin.computeGeneralizedGravity(robot.model, robot.data, q0).copy()
    t = np.arange(N) * dt
    torques = g + np.outer(np.sin(2 * np.pi * t), np.linspace(3.0, 1.0, n))
    pin_plant = _free_plant(robot, substeps=4)
    mj = MujocoPlant(robot, Friction.none(n), FreeSpace(),
                     MujocoOptions(timestep=0.00025, integrator="rk4"), control_period=dt)
    q_pin = _open_loop(pin_plant, q0, torques, 400)
    q_mj = _open_loop(mj, q0, torques, 400)
    assert np.max(np.abs(q_pin - q_mj)) < 1e-11
    # the payload moved the arm: a run without it is far from both
    q_plain = _open_loop(_free_plant(robot, substeps=4), q0, torques, N + 1)
    assert np.max(np.abs(q_plain - q_mj)) > 1e-2
    # reset detaches it in MuJoCo too: the same plant without a payload is the unloaded run
    assert np.max(np.abs(_open_loop(mj, q0, torques, N + 1) - q_plain)) < 1e-11


# ---------------------------------------------------------------- the loop


def _paper(duration=None, **overrides):
    return short_case(PAPER, "without_nn", duration, **overrides)


@pytest.fixture(scope="module")
def paper_runs():
    """The paper's base case on the compiled path, with and without a 2.7 kg payload at 1.5 s."""
    plain = build_case(_paper())
    loaded = build_case(_paper(payload={"mass": 2.7, "at": 1.5}))
    return plain, loaded, plain.run(NoCompensator(2)), loaded.run(NoCompensator(2))


def _force_error_after(result, t0=1.5):
    """(SSE of the normal force error over t >= t0, N², its largest magnitude, N).

    Measured on the paper's base case, 2.7 kg at 1.5 s: Pinocchio 19504 → 20677 N²,
    8.41 → 12.62 N; MuJoCo (Kelvin–Voigt wall) 18478 → 18634 N², 7.56 → 8.11 N.
    """
    after = result.t >= t0
    e = result.f_e[after, 0] - result.f_d[after, 0]
    return float(e @ e), float(np.max(np.abs(e)))


def _larger(loaded, plain):
    (sse1, max1), (sse0, max0) = _force_error_after(loaded), _force_error_after(plain)
    assert sse1 > 1.005 * sse0 and max1 > max0 + 0.1, ((sse1, max1), (sse0, max0))


def test_a_run_is_the_unloaded_one_up_to_the_attach_sample_and_differs_after(paper_runs):
    plain, loaded, r0, r1 = paper_runs
    assert loaded.plant.compiled(plain.dt) is not None  # the compiled period ran both
    k = 1500  # the first sample with t_k >= 1.5 s
    assert r1.completed and r0.completed
    # the state sensed at the attach sample is the step before it's: bitwise the same
    for name in ("q", "dq", "f_e", "x", "e"):
        assert np.array_equal(getattr(r0, name)[:k + 1], getattr(r1, name)[:k + 1]), name
    for name in ("tau", "ddq", "eps"):
        assert np.array_equal(getattr(r0, name)[:k], getattr(r1, name)[:k]), name
    assert not np.array_equal(r0.ddq[k], r1.ddq[k])  # q̈ under the payload from sample k
    assert np.max(np.abs(r0.q[k + 1:] - r1.q[k + 1:])) > 1e-4
    (event,) = [e for e in r1.events if e.kind == "payload_attached"]
    assert event.t == pytest.approx(1.5) and event.values["mass"] == 2.7
    assert not [e for e in r0.events if e.kind == "payload_attached"]
    assert [e.t for e in r1.events] == sorted(e.t for e in r1.events)


def test_the_compiled_period_sees_the_payload_as_the_protocol_period_does(paper_runs):
    """The compiled path calls pin.aba on the plant's model: the payload is in it.

    The two periods are bitwise the same with the payload (measured: 0.0), as without.
    """
    _, loaded, _, r1 = paper_runs
    scenario = build_case(_paper(payload={"mass": 2.7, "at": 1.5}))
    scenario.plant.compiled = lambda dt: None  # the protocol period, from Python
    r = scenario.run(NoCompensator(2))
    assert np.array_equal(r.q, r1.q) and np.array_equal(r.f_e, r1.f_e)


def test_reset_detaches_the_payload(paper_runs):
    plain, loaded, r0, r1 = paper_runs
    again = loaded.run(NoCompensator(2))  # the same plant object, reset by the run
    assert np.array_equal(again.q, r1.q) and np.array_equal(again.f_e, r1.f_e)
    without = dataclasses.replace(loaded, payload=None).run(NoCompensator(2))
    assert np.array_equal(without.q, r0.q) and np.array_equal(without.f_e, r0.f_e)


def test_the_payload_raises_the_force_error_after_it_is_attached(paper_runs):
    _, _, r0, r1 = paper_runs
    _larger(r1, r0)


def test_the_payload_runs_on_mujoco_to_completion_and_raises_the_force_error():
    base = short_case(CONFIGS / "paper_mujoco.yaml", "without_nn")
    loaded = short_case(CONFIGS / "paper_mujoco.yaml", "without_nn",
                        payload={"mass": 2.7, "at": 1.5})
    sc0, sc1 = build_case(base), build_case(loaded)
    assert isinstance(sc1.plant, MujocoPlant)
    r0, r1 = sc0.run(NoCompensator(2)), sc1.run(NoCompensator(2))
    assert r1.completed
    assert [e.t for e in r1.events if e.kind == "payload_attached"] == [pytest.approx(1.5)]
    assert np.array_equal(r0.q[:1501], r1.q[:1501])
    _larger(r1, r0)


# ---------------------------------------------------------------- the section, bad input


def test_a_case_without_payload_saves_as_before_and_one_with_it_round_trips():
    plain = _paper()
    assert "payload" not in plain.model_dump(mode="json")
    loaded = _paper(payload={"mass": 1.5, "at": 0.5, "com": [0, 0, 0.1]})
    dumped = loaded.model_dump(mode="json")
    assert dumped["payload"] == {"mass": 1.5, "at": 0.5, "com": [0.0, 0.0, 0.1],
                                 "inertia": [0.0, 0.0, 0.0]}
    assert Case.model_validate(dumped) == loaded


@pytest.mark.parametrize("payload,key", [
    ({"mass": -1.0, "at": 1.0}, "payload.mass"),
    ({"mass": 0.0, "at": 1.0}, "payload.mass"),
    ({"mass": 1.0, "at": -0.1}, "payload.at"),
    ({"mass": 1.0, "at": 3.5}, "payload.at"),
    ({"mass": 1.0, "at": 3.0}, "payload.at"),  # after the last sample (2.999 s)
    ({"mass": 1.0, "at": 1.0, "com": [0, 0]}, "payload.com"),
    ({"mass": 1.0, "at": 1.0, "inertia": [0.1, 0.01, 0.01]}, "payload.inertia"),
    ({"mass": 1.0, "at": 1.0, "inertia": [-0.1, 0.1, 0.1]}, "payload.inertia[0]"),
    ({"mass": 1.0}, "payload.at"),
    ({"mass": 1.0, "at": 1.0, "when": 2}, "payload.when"),
])
def test_a_bad_payload_is_one_line_naming_its_key(payload, key):
    with pytest.raises(ConfigError) as info:
        _paper(payload=payload)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{key}:"), msg


def test_a_payload_on_the_franka_plant_is_refused_by_the_builder():
    raw = yaml.safe_load((CONFIGS / "fr3_wall.yaml").read_text())
    case = short_case(CONFIGS / "fr3_wall.yaml", next(iter(raw["cases"])), 1.0,
                      payload={"mass": 1.0, "at": 0.5})
    with pytest.raises(ConfigError) as info:
        build_case(case)  # builds the plant, connects nothing
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("payload:") and "franka" in msg, msg


class _Rigid(Plant):
    """A user's plant with no attach_payload: a payload is refused before it is reset."""

    n, joint_names = 2, ("a", "b")

    def reset(self, q0, dq0):
        raise AssertionError("reset before the payload was refused")

    def sense(self):
        raise AssertionError

    def advance(self, tau, dt):
        raise AssertionError


def test_a_plant_without_attach_payload_is_refused_before_the_run(paper_runs):
    plain = paper_runs[0]
    with pytest.raises(ParameterError, match="^payload: plant _Rigid cannot take a payload"):
        _Rigid().attach_payload(1.0, np.zeros(3), np.zeros((3, 3)))
    scenario = dataclasses.replace(plain, plant=_Rigid(),
                                   payload=ScheduledPayload(0.5, 1.0))
    with pytest.raises(HybridImpedanceError, match="^payload: "):
        scenario.run(NoCompensator(2))


def test_attach_payload_checks_its_arguments(puma):
    plant = _free_plant(puma)
    for args, key in [((0.0, np.zeros(3), np.zeros((3, 3))), "mass"),
                      ((1.0, np.zeros(2), np.zeros((3, 3))), "com"),
                      ((1.0, np.zeros(3), -np.eye(3)), "inertia"),
                      ((1.0, np.zeros(3), np.array([[0, 1, 0], [0, 0, 0], [0, 0, 0]])),
                       "inertia")]:
        with pytest.raises(ParameterError) as info:
            plant.attach_payload(*args)
        assert info.value.key == key
