"""The compiled built-in compensators equal their Python reference on every quick-bench cell.

Each built-in has a Python ``step`` (the reference, the equations of its module) and a
compiled form (its kernel in ``kernels/``); ``python_reference()`` forces the first.
The issue's acceptance test: ``hic-bench --quick``'s grid (every scenario's first and
last variant on every shipped arm, one seed, 1 s runs), run once compiled and once on
the Python path, gives the same metrics to 1e-9 relative in every cell, and the same
outcome (ok, or the same fault at the same time).

One exception, measured and bounded here rather than hidden: the disturbance
observer's expm(−c M̂⁻¹ Δ) takes M̂'s eigenvectors from a Jacobi iteration in its
kernel and from LAPACK in its reference, which agree to ~1e-14, not to the bit. Two
kinds of cell amplify any last-bit difference (a fact of the cell, not of the
compensator: the Python path alone moves as much under a change of rounding): the
``sensing`` scenario, whose quantized encoders turn a 1e-14 rad difference into a
whole count, and the 1e6 N/m wall of ``stiffness``. There the observer is held to
its reference sample by sample on the same inputs instead
(:func:`test_the_disturbance_kernel_equals_its_step_on_the_same_inputs`). The same holds
for rbf and adaptive (:data:`NOT_BITWISE`), held to their steps on the same inputs in
those cells by tests/test_compensator_kernels.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_impedance.control.compensators import (
    DisturbanceObserver,
    MomentumObserverCompensator,
    NoCompensator,
    TimeDelayEstimation,
    python_reference,
)
from hybrid_impedance.errors import CompensatorError
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.kernels.compensators import KIND_PLUGIN
from hybrid_impedance.studies.bench.grid import build_grid
from hybrid_impedance.studies.bench.runner import DETERMINISTIC_EXCLUDE, run_bench

from .conftest import PAPER, ROOT, short_case

#: The built-ins with a compiled form: all but identified (its regressor runs from Python).
COMPILED = ["none", "nn", "momentum_observer", "disturbance_observer", "time_delay", "rbf",
            "adaptive", "force_integral", "eso"]
#: Those whose kernels are not bit-identical to their reference (module docstring): the
#: disturbance observer's Jacobi eigenvectors; rbf's exponentials (numpy's vectorised exp
#: and numba's scalar one differ in the last bit for 4.6 % of arguments, measured); the
#: adaptive law's Cholesky, Taylor exponential and Newton–Euler on the parameters
#: (tests/test_compensator_kernels.py holds both to their steps on the same inputs).
NOT_BITWISE = ("disturbance_observer", "rbf", "adaptive")


def _close(a, b, rel=1e-9) -> bool:
    """Equal numbers to ``rel`` relative (NaN equals NaN), other values exactly."""
    if isinstance(a, bool) or not isinstance(a, (int, float)):
        return a == b
    if not isinstance(b, (int, float)):
        return False
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= rel * max(abs(a), abs(b)) or a == b


def _cells(rows) -> dict:
    return {(r["arm"], r["scenario"], r["variant"], r["compensator"]): r for r in rows}


@pytest.fixture(scope="module")
def quick_rows(tmp_path_factory):
    """The quick grid of the compiled built-ins, compiled and on the Python path."""
    grid = build_grid(compensators=COMPILED, quick=True)
    tmp = tmp_path_factory.mktemp("quick")
    fast = run_bench(grid, tmp / "compiled", workers=1, progress=False).rows
    with python_reference():
        slow = run_bench(grid, tmp / "python", workers=1, progress=False).rows
    return _cells(fast), _cells(slow)


def _amplifying(key) -> bool:
    """A cell that amplifies a last-bit difference (module docstring), for the eigen-step."""
    arm, scenario, variant, comp = key
    return comp in NOT_BITWISE and (
        scenario == "sensing" or (scenario == "stiffness" and float(variant) >= 1e6))


def test_every_quick_cell_equals_the_python_reference(quick_rows):
    fast, slow = quick_rows
    assert fast.keys() == slow.keys() and {k[3] for k in fast} == set(COMPILED)
    skip = set(DETERMINISTIC_EXCLUDE) | {"trace"}
    exempt = [k for k in fast if _amplifying(k)]
    assert len(exempt) < len(fast) // 10  # a few cells, named in the module docstring
    for key, a in fast.items():
        b = slow[key]
        assert a["status"] == b["status"], (key, a.get("error"), b.get("error"))
        if key in exempt:
            continue
        for name in a.keys() - skip:
            assert _close(a[name], b[name]), (key, name, a[name], b[name])


def test_the_disturbance_kernel_equals_its_step_on_the_same_inputs():
    """In a cell that amplifies rounding: the kernel and the Python step, sample by sample.

    The Python step runs the loop (the reference's trajectory); at every sample the
    compiled form, on a state of its own, gets the very same input and its torque
    must equal the step's to 1e-9 relative.
    """
    from hybrid_impedance.control.compensators import CompileContext
    from hybrid_impedance.kernels import compensators as kc
    from hybrid_impedance.kernels.records import INPUT, STEP
    from hybrid_impedance.schema.config import parse_config
    from hybrid_impedance.studies.bench.grid import build_grid

    point = build_grid(["paper"], ["sensing"], ["disturbance_observer"], quick=True).points[0]
    cc = parse_config(point.config, point.base_dir, name="x").cases["disturbance_observer"]
    sc = build_case(cc)

    class Shadow(DisturbanceObserver):
        def start(self, inp):
            super().start(inp)
            n, m = inp.model.n, len(inp.x)
            self.form = DisturbanceObserver.compiled(self, CompileContext(
                n, m, inp.dt, inp.model, inp.force_mask, inp.Md, inp.Bd, inp.Kd))
            self.ci, self.rec = np.zeros(INPUT.size(n, m)), np.zeros(STEP.size(n, m))
            self.k, self.worst = 0, 0.0

        def step(self, inp):
            res = super().step(inp)
            f, n = self.form, inp.model.n
            f.terms(inp.q, inp.dq, f.aux)
            self.ci[INPUT.slice("tau_prev", n, len(inp.x))] = inp.tau_prev
            phi, tau = np.zeros(len(inp.x)), np.zeros(n)
            assert kc.compensator_step(f.kind, f.state, f.params, f.aux, self.k, inp.dt, inp.q,
                                       inp.dq, inp.M, inp.h, inp.J, inp.w_e, self.ci, self.rec,
                                       phi, tau) == 0
            scale = np.max(np.abs(res.tau)) + 1e-300
            self.worst = max(self.worst, float(np.max(np.abs(tau - res.tau))) / scale)
            self.k += 1
            return res

    comp = Shadow(cc.compensator.bandwidth)
    with python_reference():
        r = sc.run(comp)
    assert comp.k == len(r.t) > 500 and comp.worst <= 1e-9


def test_the_observers_act_on_the_quick_grid(quick_rows):
    """Not a vacuous equality: each observer changes the force tracking from none's."""
    fast, _ = quick_rows
    for comp in ("momentum_observer", "disturbance_observer", "time_delay"):
        moved = [k for k, r in fast.items() if k[3] == comp and r["status"] == "ok"
                 and r["sse_fe"] != fast[(*k[:3], "none")]["sse_fe"]]
        assert moved, comp


@pytest.mark.parametrize("path", [PAPER, ROOT / "configs" / "panda_wall.yaml"])
@pytest.mark.parametrize("make", [lambda: MomentumObserverCompensator(50.0),
                                  lambda: DisturbanceObserver(50.0),
                                  lambda: DisturbanceObserver(50.0, c=20.0),
                                  TimeDelayEstimation])
def test_compiled_observer_equals_its_python_step_sample_by_sample(path, make):
    """The fused loop's compiled observer and its Python step: the same τ_c at every sample."""
    sc = build_case(short_case(path, "without_nn", 0.3))
    fast = sc.run(make())
    with python_reference():
        slow = sc.run(make())
    assert fast.completed and slow.completed
    for name in ("q", "dq", "tau", "f_e", "x_t"):
        scale = np.max(np.abs(getattr(slow, name))) + 1e-300
        assert np.max(np.abs(getattr(fast, name) - getattr(slow, name))) <= 1e-9 * scale, name
    assert np.any(fast.tau != sc.run(NoCompensator(sc.task.m)).tau)


class Diverging(MomentumObserverCompensator):
    """The built-in observer whose compiled form returns NaN torques after 50 samples."""

    def compiled(self, ctx):
        import numba

        from hybrid_impedance.control.compensators import CompiledForm

        @numba.njit
        def nan_after(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi, tau):
            if k >= 50:
                tau[0] = np.nan
            return 0

        return CompiledForm(KIND_PLUGIN, np.zeros(1), np.zeros(0), kernel=nan_after)


class Raising(MomentumObserverCompensator):
    """A compiled form whose terms raise at the 20th sample."""

    def compiled(self, ctx):
        form = super().compiled(ctx)
        calls = []

        def terms(q, dq, aux):
            calls.append(1)
            if len(calls) > 20:
                raise FloatingPointError("terms blew up")
            form.terms(q, dq, aux)

        import dataclasses

        return dataclasses.replace(form, terms=terms)


class BadCode(MomentumObserverCompensator):
    """A plug-in kernel returning a nonzero code at the 10th sample."""

    def compiled(self, ctx):
        import numba

        from hybrid_impedance.control.compensators import CompiledForm

        @numba.njit
        def refuse(S, hp, aux, k, dt, q, dq, M, h, J, w_e, ci, rec, phi, tau):
            return 7 if k >= 10 else 0

        return CompiledForm(KIND_PLUGIN, np.zeros(1), np.zeros(0), kernel=refuse)


@pytest.mark.parametrize("cls, k", [(Diverging, 50), (Raising, 20), (BadCode, 10)])
def test_a_failing_compiled_compensator_is_a_fault_with_its_samples(cls, k):
    """A non-finite output, a raise or a nonzero code: a compensator_fault, samples kept."""
    sc = build_case(short_case(PAPER, "without_nn", 0.2))
    r = sc.run(cls(50.0))
    assert not r.completed and r.fault.kind == "compensator_fault" and len(r) == k
    assert r.fault.time == pytest.approx(k * 1e-3)
    assert np.all(np.isfinite(r.tau[:k])) and r.events[-1].kind == "compensator_fault"


class NaNDecay(MomentumObserverCompensator):
    """The built-in observer's own compiled form with a NaN decay: r is NaN from k = 1."""

    def compiled(self, ctx):
        form = super().compiled(ctx)
        form.params[:] = np.nan
        return form


def test_the_fused_step_faults_on_a_non_finite_builtin_output():
    """A built-in's kernel inside the fused period: a NaN torque is its fault, at that sample."""
    sc = build_case(short_case(PAPER, "without_nn", 0.1))
    assert sc.controller(NaNDecay(50.0)).compiled() is not None  # the fused period runs it
    r = sc.run(NaNDecay(50.0))
    assert not r.completed and r.fault.kind == "compensator_fault" and len(r) == 1
    assert "non-finite" in str(r.fault)


def test_compensator_error_is_in_the_exception_root():
    from hybrid_impedance.errors import HybridImpedanceError

    assert issubclass(CompensatorError, HybridImpedanceError)
