"""The Franka plant's compiled cycle against its Python path, on replayed robot states.

No robot and no simulator: :class:`~hybrid_impedance.plants.franka.replay.ReplayDriver`
stands in for pylibfranka and replays the states of configs/fr3_wall.yaml's
case run on our own plant, so both paths see the same states and their
residual, wrench and sent torque can be compared sample by sample.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hybrid_impedance.errors import SimulationFault

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "fr3_wall.yaml"
LEAD = 1 + 1000 + 300  # the approach move at rest (1 s) and the tare (0.3 s): states held


@pytest.fixture(scope="module")
def recording():
    """1 s of the without-NN case on our own plant: q, q̇ and τ_J as a robot would send them."""
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka.replay import Recording
    from hybrid_impedance.schema import PlantChoice

    case = load_case(CONFIG, "without_nn")[0]
    case = case.model_copy(update={"plant": PlantChoice(), "simulation":
                                   case.simulation.model_copy(update={"duration": 1.0})})
    sc = build_case(case)
    from hybrid_impedance.control.compensators import NoCompensator

    log = sc.run(NoCompensator(sc.task.m))
    tau_J = np.empty_like(log.tau)
    tau_J[0] = log.tau[0]
    tau_J[1:] = log.tau[:-1] - log.tau_friction[:-1]  # link side: the friction is the joint's
    return Recording(log.q, log.dq, tau_J).held(LEAD)


def _run(recording, cycle: str, **options):
    from hybrid_impedance.experiment.franka import load_case, run_case
    from hybrid_impedance.plants.franka.replay import ReplayDriver

    case, opts = load_case(CONFIG, "without_nn", dict(options, cycle=cycle))
    case = case.model_copy(update={"simulation": case.simulation.model_copy(
        update={"duration": 0.9})})
    driver = ReplayDriver(recording)
    try:
        run, plant = run_case(case, opts, driver=driver)
    except SimulationFault as exc:
        return exc, exc.plant.record(), driver  # type: ignore[attr-defined]
    return run, plant.record(), driver


@pytest.mark.parametrize("shaping", [{}, {"handover_time": 0.0, "cutoff_frequency": 100.0}])
def test_the_compiled_cycle_sends_what_the_python_path_sends(recording, shaping):
    """Residual, wrench, normal force and every torque equal to 1e-12 over a replayed run.

    Also with a step at the hand-over (no blend) through libfranka's low-pass, where the
    rate limit acts.
    """
    run_c, rec_c, drv_c = _run(recording, "compiled", **shaping)
    run_p, rec_p, drv_p = _run(recording, "python", **shaping)
    assert run_c.result.completed and run_p.result.completed
    assert len(rec_c["t"]) == len(rec_p["t"]) == 901
    r_c, r_p = run_c.result.tau_contact, run_p.result.tau_contact  # the observer's residual
    assert np.max(np.abs(r_p)) > 1.0  # the contact is in the residual (N·m)
    np.testing.assert_allclose(r_c, r_p, rtol=0, atol=1e-12)
    assert np.max(np.abs(rec_p["wrench"][:, 2])) > 5.0  # pressing: several N on the table
    for name in ("wrench", "f_n", "tau", "tau_cmd", "tau_sent"):
        np.testing.assert_allclose(rec_c[name][:-1], rec_p[name][:-1], rtol=0, atol=1e-12,
                                   err_msg=name)
    np.testing.assert_array_equal(rec_c["rate_limited"], rec_p["rate_limited"])
    # the step from the hold to the controller (ĝ 20 % off g) meets the rate limit
    assert rec_p["rate_limited"].any() == bool(shaping)
    np.testing.assert_allclose(drv_c.last_command.tau_J, drv_p.last_command.tau_J, atol=1e-12)


@pytest.mark.parametrize(("option", "kind"), [({"max_contact_force": 3.0}, "contact_force"),
                                              ({"tau_margin": 0.05}, "torque_limit"),
                                              ({"workspace_min": (0.0, -1.0, 0.0),
                                                "workspace_max": (1.0, 1.0, 0.45)},
                                               "workspace")])
def test_both_paths_stop_at_the_same_sample_with_the_same_message(recording, option, kind):
    faults = []
    for cycle in ("compiled", "python"):
        fault, rec, driver = _run(recording, cycle, **option)
        assert isinstance(fault, SimulationFault), (cycle, fault)
        faults.append((fault.kind, str(fault), len(rec["t"]), driver.last_command.motion_finished))
    assert faults[0] == faults[1]
    assert faults[0][0] == kind and faults[0][3]  # the arm was sent a stop


def test_the_compiled_wrench_is_numpys_pseudo_inverse():
    """F = (Jᵀ)⁺ r through the Jacobi SVD: pinv's to 1e-12, full rank and rank-deficient."""
    from hybrid_impedance.experiment.build import load_robot
    from hybrid_impedance.experiment.franka import load_case
    from hybrid_impedance.plants.franka.cycle import CompiledCycle

    rng = np.random.default_rng(3)
    robot = load_robot(load_case(CONFIG)[0].robot)
    inf3 = np.full(3, np.inf)
    sense = {"normal": np.array([0.0, 0.0, 1.0]), "has_normal": 1.0, "box_min": -inf3,
             "box_max": inf3, "contact_threshold": 1.0, "max_contact_force": np.inf,
             "approach_speed": np.inf, "rcond": 1e-6}
    command = dict.fromkeys(("tau_max", "dq_max", "q_hi", "rate_max", "kp", "kd"), 1.0)
    command.update(q_lo=-1.0, rate_limit=1.0, cutoff=0.0, handover=0.0)
    cy = CompiledCycle(robot, 50.0, sense, command)
    from hybrid_impedance.robot.momentum import MomentumObserver

    obs = MomentumObserver(robot, 50.0, 1e-3, data=robot.model.createData())
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    for elbow in (-2.0, -1e-9):  # q4 ≈ 0: the FR3's elbow stretched, J loses rank
        q[3] = elbow
        cy.reset(q, np.zeros(7))
        obs.reset(q, np.zeros(7))
        for _ in range(5):
            dq, tau = rng.normal(size=7) * 0.1, rng.normal(size=7) * 5
            cy.sense(q, dq, tau)
            r = obs.update(q, dq, tau)
            J = robot.tool_jacobian(q)
            np.testing.assert_allclose(cy.r, r, rtol=0, atol=1e-12)
            np.testing.assert_allclose(cy.w, -obs.wrench_on_tool(J, r), rtol=0, atol=1e-12)


def test_an_unknown_cycle_is_one_line_at_its_key():
    from hybrid_impedance.errors import ParameterError
    from hybrid_impedance.plants.franka_options import FrankaOptions

    with pytest.raises(ParameterError) as e:
        FrankaOptions(cycle="fast")
    assert e.value.key == "cycle" and "compiled, python" in str(e.value)
