"""The force integral's and the ESO's kernels are their Python steps, bit for bit, in the loop.

``force_integral`` and ``eso`` (kernels/integral.py) run inside the fused compiled
control period (KIND_FORCE_INTEGRAL, KIND_ESO); their Python ``step`` is the reference.
Both reproduce the reference's scalar operations in order, with every numpy-computed
constant passed in, so the closed-loop logs must be equal exactly, not to a tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_impedance.control.compensators import python_reference
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.experiment.run import make_compensator

from .conftest import PAPER, ROOT, short_case

RUNS = {"paper": (PAPER, "without_nn", 1.0),
        "panda": (ROOT / "configs" / "panda_wall.yaml", "without_nn", 0.6)}
CASES = [("force_integral", {}), ("force_integral", {"gain": 4.0, "limit": 5.0}),
         ("eso", {}), ("eso", {"bandwidth": 200.0})]


@pytest.mark.parametrize("run", ["paper", "panda"])
@pytest.mark.parametrize("name, options", CASES)
def test_the_kernel_runs_fused_and_equals_the_python_step_exactly(monkeypatch, run, name,
                                                                  options):
    """The compiled run never calls the Python step, and its logs are the reference's."""
    path, case, duration = RUNS[run]
    cc = short_case(path, case, duration, compensator={"type": name, **options})
    sc = build_case(cc)

    def build():
        comp, _, _ = make_compensator(cc.compensator, sc.task.m, lambda: None, cc.seed)
        return comp

    comp = build()

    def refuse(self, inp):
        raise AssertionError("the Python step ran on the compiled path")

    monkeypatch.setattr(type(comp), "step", refuse)
    fast = sc.run(comp)
    monkeypatch.undo()
    with python_reference():
        slow = sc.run(build())
    assert fast.completed and slow.completed
    assert np.abs(slow.phi).max() > 0  # the compensator acted
    for field in ("q", "dq", "tau", "f_e", "phi", "eps"):
        assert np.array_equal(getattr(fast, field), getattr(slow, field)), field


def test_a_force_axis_without_gain_stays_on_the_python_path_and_is_refused():
    """B_d = 0 on a force axis: no compiled form; the Python step refuses it (as before)."""
    from hybrid_impedance.control.compensators import ForceIntegral
    from hybrid_impedance.control.compensators.base import CompileContext

    ctx = CompileContext(2, 2, 0.001, None, np.array([False, True]), np.array([2.5, 2.5]),
                         np.array([50.0, 0.0]), np.array([250.0, 0.0]))
    assert ForceIntegral().compiled(ctx) is None
    assert ForceIntegral(gain=3.0).compiled(ctx) is not None
