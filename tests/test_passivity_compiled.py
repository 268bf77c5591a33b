"""The passivity layers inside the compiled control step equal their Python path (issue 28).

With a layer on, the controller offers its compiled pieces and the layers run inside
the fused step (``kernels.passivity.layers_compiled`` at the seam where Φ joins ẍ_t);
``python_layers()`` forces the period that calls ``PassivityLayers.apply`` between the
controller's kernels (the same compensator kernel), the reference. On the paper arm and
the Panda, on the 10⁶ N/m wall (``hic-bench``'s ``stiffness``) and on the paper task,
with the tank, the guard and both: the same torques and forces to 1e-9 relative at
every sample, the same events (the guard's, with their frequency, and the tank's), the
same per-sample layer log.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_impedance.control.passivity import python_layers, python_layers_forced
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.experiment.run import build_compensator
from hybrid_impedance.registry import SENSORS, SensorContext
from hybrid_impedance.schema.config import parse_config
from hybrid_impedance.simulation.loop import simulate
from hybrid_impedance.studies.bench.grid import build_grid

#: The cells: arm, scenario (each scenario's last variant, the quick grid's 1 s runs).
CELLS = [(arm, s) for arm in ("paper", "panda_wall") for s in ("stiffness", "paper")]
LAYERS = ("passivity", "guard", "both")
#: none, and one whose Φ the tank pays for (its own compiled kernel on both paths)
COMPENSATORS = ["none", "time_delay"]
#: s: long enough for the arms to reach the wall and bounce on it
DURATION = 3.0
#: J: a tank far below the tasks' energy (their default bound), so that it runs low and
#: scales (α < 1) and the comparison covers the tank acting, not only its books
SMALL_TANK = {"bound": 0.2, "high": 0.1}


def _cases(arm: str, scenario: str) -> dict:
    grid = build_grid([arm], [scenario], COMPENSATORS, 1, quick=True, duration=DURATION,
                      layers=list(LAYERS), validate=False)
    point = grid.points[-1]  # the last variant: stiffness's 10⁶ N/m
    for over in point.config["cases"].values():
        tank = over.get("controller", {}).get("passivity")
        if tank is not None:
            tank.update(SMALL_TANK)
    cases = parse_config(point.config, point.base_dir).cases
    return {name: c for name, c in cases.items() if "+" in name}


def _run(case):
    sc = build_case(case)
    comp = build_compensator(case.compensator, sc.task.m, case.seed, lambda: None,
                             sc.compensator_acceleration())
    ctl = sc.controller(comp)
    r = simulate(sc.plant, ctl, sc.reference, sc.q0, limits=sc.limits,
                 sensors=SENSORS.build(sc.sensors, SensorContext(sc.robot.n, sc.dt)),
                 payload=sc.payload)
    return ctl, r


def _close(a: np.ndarray, b: np.ndarray, rel: float = 1e-9) -> bool:
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= rel * np.maximum(
        np.abs(a), np.abs(b)) + (a == b)))


@pytest.mark.parametrize("arm,scenario", CELLS)
def test_compiled_layers_equal_their_python_path(arm, scenario):
    cases = _cases(arm, scenario)
    assert sorted(cases) == sorted(f"{c}+{suffix}" for c in COMPENSATORS
                                   for suffix in ("guard", "tank", "tank+guard"))
    for name, case in cases.items():
        ctl, fast = _run(case)
        assert ctl.compiled() is not None, name  # the run took the compiled period
        with python_layers():
            ref_ctl, slow = _run(case)
            assert ref_ctl.compiled() is None
        assert fast.completed == slow.completed and len(fast.t) == len(slow.t), name
        for key in ("tau", "f_e", "x", "xdd_t", "phi"):
            assert _close(getattr(fast, key), getattr(slow, key)), (name, key)
        ev = [(e.t, e.kind, sorted(e.values)) for e in ctl.layers.events]
        assert ev == [(e.t, e.kind, sorted(e.values)) for e in ref_ctl.layers.events], name
        for a, b in zip(ctl.layers.events, ref_ctl.layers.events):
            assert all(np.isclose(a.values[k], b.values[k], rtol=1e-9, atol=0)
                       for k in a.values), name
        La, Lb = ctl.layers.log(), ref_ctl.layers.log()
        for key in ("T", "alpha", "p", "h", "kappa_f", "kappa_b", "band_rms"):
            assert _close(getattr(La, key), getattr(Lb, key)), (name, key)
        kinds = {e.kind for e in fast.events}
        assert {e.kind for e in ctl.layers.events} <= kinds | {
            "guard_engaged", "guard_released", "tank_empty", "tank_refilled"}


def test_the_stiff_wall_exercises_both_layers_compiled():
    """The equality above is not vacuous: on the paper arm's 10⁶ N/m wall, compiled, the
    guard engages (an event with its frequency in the band) and the tank scales (α < 1)."""
    ctl, r = _run(_cases("paper", "stiffness")["none+tank+guard"])
    assert ctl.compiled() is not None and r.completed
    engaged = [e for e in ctl.layers.events if e.kind == "guard_engaged"]
    lo, hi = ctl.layers.guard.band
    assert engaged and all(lo <= e.values["frequency"] <= hi for e in engaged)
    log = ctl.layers.log()
    assert len(log.alpha) == len(r.t) and log.alpha.min() < 1.0
    assert np.all(log.T >= 0) and np.all(log.T <= ctl.layers.tank.bound)


def test_python_layers_restores_the_switch():
    assert not python_layers_forced()
    with python_layers():
        assert python_layers_forced()
    assert not python_layers_forced()


def test_the_run_s_events_are_the_same_on_both_paths():
    """``BuiltCase.run`` merges the layers' events into the run's (by time): the compiled
    run's list equals the Python path's, contact events and guard events together."""
    case = _cases("paper", "stiffness")["none+guard"]
    sc = build_case(case)
    fast = sc.run(build_compensator(case.compensator, sc.task.m, case.seed, lambda: None))
    with python_layers():
        slow = sc.run(build_compensator(case.compensator, sc.task.m, case.seed, lambda: None))
    assert any(e.kind == "guard_engaged" for e in fast.events)
    assert [(e.t, e.kind) for e in fast.events] == [(e.t, e.kind) for e in slow.events]
    assert [e.values for e in fast.events] == [e.values for e in slow.events]
