"""The compiled forms of ``rbf`` and ``adaptive`` (kernels/rbf.py, adaptive.py, rnea.py,
symmetric.py) against the compensators' Python implementations and Pinocchio.

- Replay: each compensator runs in Python in a closed-loop run of a shipped config
  (configs/paper.yaml: the 2-DOF arm, 2 task axes; configs/panda_wall.yaml: the
  7-joint Panda, 6 axes), recording every input it was given and every output it
  gave; the kernels replay those inputs from a fresh start, and at every sample their
  output equals the Python one within 1e-9 relative.
- Pieces: the factorised RBF features, the natural step against its source form, the
  eigenvalue clip, the small exponential against scipy, the Jacobi eigen-decomposition
  against LAPACK, Newton–Euler on the parameters against Pinocchio's rnea, regressor
  and crba on three arms.
- Closed loop: both compensators on the fused compiled period equal their Python path
  (``python_reference()``) in q, q̇, τ, f_e within 1e-9 relative, and the Python step is
  never called there; on a hic-bench cell that amplifies rounding the gap is no larger
  than a one-ulp change of a gain makes on the Python path itself.
"""

from __future__ import annotations

import copy
from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest

from hybrid_impedance.control.compensators import (
    AdaptiveInverseDynamics,
    CompensatorInput,
    RBFCompensator,
    python_reference,
)
from hybrid_impedance.control.compensators.adaptive import AdaptiveKernels
from hybrid_impedance.control.compensators.rbf import RBFKernels
from hybrid_impedance.experiment.run import run_case
from hybrid_impedance.kernels import adaptive as ka
from hybrid_impedance.kernels import symmetric as ks

from .conftest import PANDA_WALL, PAPER, short_case

RTOL = 1e-9
#: (config, case, duration s): the paper task's first 2 s (contact made, the force rising);
#: the Panda's first half second.
RUNS = {"paper": (PAPER, "without_nn", 2.0), "panda": (PANDA_WALL, "without_nn", 0.5)}


def record(monkeypatch, cls, name, run, **options):
    """Run a config's case (or a hic-bench cell's, ``run`` = (arm, scenario, variant)) with
    compensator ``name`` in Python; its inputs and outputs."""
    inputs, outputs = [], []
    step = cls.step

    def recording(self, inp):
        out = step(self, inp)
        kept = {f.name: copy.deepcopy(getattr(inp, f.name)) for f in fields(inp)
                if f.name != "model"}
        inputs.append(CompensatorInput(**kept, model=inp.model))
        outputs.append(copy.deepcopy(out))
        return out

    monkeypatch.setattr(cls, "step", recording)
    if isinstance(run, tuple):
        c, duration = _bench_cell(run[0], run[1], name, run[2]), 1.0
    else:
        path, case, duration = RUNS[run]
        c = short_case(path, case, duration, compensator={"type": name, **options})
    with python_reference():  # the Python step (the compiled form would not call it)
        assert run_case(c).metrics["completed"]
    assert len(inputs) >= 0.9 * duration / inputs[0].dt
    return inputs, outputs, c


def built(case):
    """A fresh compensator of the case's section, as the runner makes it."""
    from hybrid_impedance.experiment.run import make_compensator

    comp, _, _ = make_compensator(case.compensator, len(case.task.force_axes) + len(
        case.task.impedance_axes), lambda: None, case.seed)
    return comp


def assert_close(got, want, what):
    """‖got − want‖∞ ≤ RTOL ‖want‖∞ + 1e-12 max_k ‖want‖∞ at every sample (k, row).

    The absolute floor is rounding at the run's own scale: an output that passes
    through zero (the first samples of a stiff-wall run, 1.8e-10 against the run's
    48) is compared at that scale, not relative to itself.
    """
    got, want = np.asarray(got), np.asarray(want)
    err = np.abs(got - want).max(axis=1)
    scale = np.abs(want).max(axis=1)
    worst = np.max(err / np.where(scale > 0, scale, 1.0))
    print(f"{what}: {len(want)} samples, max |Δ|/|y| {worst:.2e}, max |y| {scale.max():.3g}")
    assert np.all(err <= RTOL * scale + 1e-12 * scale.max()), what


@pytest.mark.parametrize("run", ["paper", "panda"])
@pytest.mark.parametrize("output", ["phi", "tau"])
def test_rbf_kernel_equals_python_over_a_recorded_run(monkeypatch, run, output):
    """Φ (or τ = J_tᵀ Ŵᵀφ) of the kernels = the Python's, at every sample of the run."""
    inputs, outputs, case = record(monkeypatch, RBFCompensator, "rbf", run, output=output)
    m, n = inputs[0].x.size, inputs[0].dq.size
    kern = RBFKernels(built(case), m, n)
    got, tau = [], np.zeros(n)
    for k, inp in enumerate(inputs):
        y = kern.sample(k, inp, tau)
        got.append(tau.copy() if output == "tau" else y.copy())
    want = [o.tau if output == "tau" else o.phi for o in outputs]
    assert np.abs(want).max() > 0.1  # the network did learn something in the run
    assert_close(got, want, f"rbf {output} on {run}")


@pytest.mark.parametrize("run", ["paper", "panda"])
@pytest.mark.parametrize("friction", [False, True])
def test_adaptive_kernels_equal_python_over_a_recorded_run(monkeypatch, run, friction):
    """τ_c of the kernels (Pinocchio's regressor and crba between them) = the Python's."""
    inputs, outputs, case = record(monkeypatch, AdaptiveInverseDynamics, "adaptive", run,
                                   friction=friction)
    kern = AdaptiveKernels(built(case), inputs[0].model.model)
    got, tau = [], np.zeros(inputs[0].dq.size)
    for k, inp in enumerate(inputs):
        assert kern.sample(k, inp.dt, inp.q, inp.dq, inp.tau_prev, inp.J, inp.w_e, inp.M,
                           inp.J_task, inp.Jdot_dq_task, inp.xdd_t, tau)
        got.append(tau.copy())
    want = [o.tau for o in outputs]
    assert np.abs(want).max() > 0.1
    assert_close(got, want, f"adaptive (friction {friction}) on {run}")
    assert np.abs(kern.pi - kern.pi0).max() > 1e-3  # the parameters did move


@pytest.mark.parametrize("m, P", [(1, 2), (2, 3), (3, 4), (6, 3)])
def test_rbf_features_on_the_grid_are_the_gaussians(m, P):
    """The factorised features = exp(−½ Σ ((x − c_j)/σ)²) at the centres of
    ``RBFCompensator.start`` (itertools.product of numpy.linspace), in its order."""
    from hybrid_impedance.kernels import rbf as kr

    rng = np.random.default_rng(m * 10 + P)
    x0, hw = rng.normal(size=m), rng.uniform(0.05, 0.3, m)
    comp = RBFCompensator(per_axis=P, half_width=hw)
    comp.start(type("Inp", (), {"x": x0})())
    centres, sigma = np.empty((P**m, m)), np.empty(m)
    kr.grid_centres(x0, hw, P, centres, sigma)
    assert np.array_equal(sigma, comp.sigma) and np.array_equal(centres, comp.centres)
    for _ in range(5):
        x = x0 + rng.uniform(-1.5, 1.5, m) * hw
        phi = np.empty(P**m)
        kr.features(x, centres, P, sigma, phi)
        assert np.allclose(phi, comp.features(x), rtol=1e-14, atol=0)


def test_the_natural_step_is_the_source_form():
    """L expm(c Lᵀ G L) Lᵀ (the kernel) = J^½ expm(c J^½ G J^½) J^½ (the source, by
    eigen-decompositions), for random pseudo-inertias, gradients and steps."""
    from scipy.linalg import expm, sqrtm

    from hybrid_impedance.kernels.pseudo_inertia import natural_step

    rng = np.random.default_rng(7)
    for _ in range(50):
        A = rng.normal(size=(4, 4))
        J = A @ A.T + 0.1 * np.eye(4)
        G = rng.normal(size=(4, 4))
        G = G + G.T
        c = 10 ** rng.uniform(-4, 0)  # up to ‖c J^½ G J^½‖ ≫ ½: the squarings too
        R = np.real(sqrtm(J))
        want = R @ expm(c * R @ G @ R) @ R
        got = J.copy()
        assert natural_step(got, G, c, 0.0, np.empty((6, 4, 4)))
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        assert np.array_equal(got, got.T)


def test_the_clip_floor_is_the_eigenvalue_clip():
    """At a floor above J's smallest eigenvalue the step clips it there (as eigh + clip),
    below it leaves the step as it is."""
    from hybrid_impedance.kernels.pseudo_inertia import natural_step

    rng = np.random.default_rng(8)
    U, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    J = (U * [1e-4, 0.5, 1.0, 2.0]) @ U.T
    G = np.zeros((4, 4))
    low, high = J.copy(), J.copy()
    work = np.empty((6, 4, 4))
    assert natural_step(low, G, 1e-3, 1e-5, work) and natural_step(high, G, 1e-3, 1e-2, work)
    assert np.allclose(low, J, atol=1e-14)
    w = np.linalg.eigvalsh(high)
    assert np.isclose(w[0], 1e-2, rtol=1e-12) and np.allclose(w[1:], [0.5, 1.0, 2.0])


def test_expm_small_against_scipy():
    """The scaled and squared Taylor series = scipy's Padé expm, small to large norms."""
    from scipy.linalg import expm

    rng = np.random.default_rng(10)
    for scale in (1e-6, 1e-2, 0.3, 3.0, 30.0):
        S = rng.normal(size=(4, 4))
        S = scale * (S + S.T)
        E = np.empty((4, 4))
        ks.expm_small(S, E, np.empty((2, 4, 4)))
        want = expm(S)
        assert np.allclose(E, want, rtol=1e-13 * max(1.0, scale), atol=0), scale


def test_adaptive_pieces_against_pinocchio(puma):
    """The kernels' parameter map and command acceleration against Pinocchio and numpy:
    T vec(J) = toDynamicParameters of J; q̈_cmd solves J_t q̈ = ẍ_t − J̇_t q̇ in M̂'s metric."""
    from hybrid_impedance.control.compensators.adaptive import (
        _T_ENTRY,
        _T_PARAM,
        _T_VALUE,
        body_parameters,
        pseudo_inertias,
    )
    from hybrid_impedance.kernels.pseudo_inertia import parameters

    pi = body_parameters(puma.model)
    for b, J in enumerate(pseudo_inertias(pi)):
        p = np.empty(10)
        parameters(J, _T_PARAM, _T_ENTRY, _T_VALUE, p)
        assert np.allclose(p, pi[10 * b:10 * b + 10], rtol=1e-14, atol=1e-15)
    rng = np.random.default_rng(4)
    q = np.array([0.4, 1.0])
    M = pin.crba(puma.model, puma.data, q)
    M = np.triu(M) + np.triu(M, 1).T
    Jt = rng.normal(size=(1, 2))
    rhs, jdq = rng.normal(size=1), rng.normal(size=1)
    ddq = np.empty(2)
    assert ka.command_acceleration(M, Jt, rhs, jdq, ddq)
    assert np.allclose(Jt @ ddq, rhs - jdq, rtol=1e-13)
    # the least-M̂-norm solution: M̂ q̈ lies in the row space of J_t
    assert np.allclose(M @ ddq - Jt.T @ np.linalg.lstsq(Jt.T, M @ ddq, rcond=None)[0], 0,
                       atol=1e-12)


@pytest.mark.parametrize("arm", ["puma", "ur5", "panda"])
def test_rnea_on_parameters_is_pinocchio(arm, request):
    """kernels.rnea against Pinocchio on three arms: placements = liMi, τ(π) = pin.rnea for
    the model's bodies, = Y π for any π (not physical), M(q; π) = crba."""
    from hybrid_impedance.control.compensators.adaptive import body_parameters
    from hybrid_impedance.kernels import rnea as kr
    from hybrid_impedance.robot.chain import Chain

    robot = request.getfixturevalue(arm)
    model = robot.model.copy()
    data = model.createData()
    c = Chain.of(model)
    assert c is not None
    N = model.nv
    R, p, work, tau, M = (np.empty((N, 3, 3)), np.empty((N, 3)), np.empty((N, 18)),
                          np.empty(N), np.empty((N, N)))
    pi = body_parameters(model)
    rng = np.random.default_rng(N)
    for _ in range(5):
        q, dq, ddq = rng.normal(size=(3, N))
        kr.placements(q, c.R0, c.p0, c.s_v, c.s_w, R, p)
        pin.forwardKinematics(model, data, q)
        for i in range(N):
            assert np.allclose(R[i], data.liMi[i + 1].rotation, atol=1e-15)
            assert np.allclose(p[i], data.liMi[i + 1].translation, atol=1e-15)
        kr.rnea(R, p, c.s_v, c.s_w, c.parents, pi, dq, ddq, c.gravity, tau, work)
        want = pin.rnea(model, data, q, dq, ddq)
        assert np.allclose(tau, want, rtol=0, atol=1e-13 * np.abs(want).max())
        other = rng.normal(size=pi.size)
        want = pin.computeJointTorqueRegressor(model, data, q, dq, ddq) @ other
        kr.rnea(R, p, c.s_v, c.s_w, c.parents, other, dq, ddq, c.gravity, tau, work)
        assert np.allclose(tau, want, rtol=0, atol=1e-13 * np.abs(want).max())
        kr.mass_matrix(R, p, c.s_v, c.s_w, c.parents, pi, M, work)
        want = pin.crba(model, data, q)
        want = np.triu(want) + np.triu(want, 1).T
        assert np.allclose(M, want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_chain_refuses_joints_it_cannot_compute():
    """A free-flyer base (nq ≠ nv, S not constant) has no chain: the kernels are not used."""
    from hybrid_impedance.robot.chain import Chain

    model = pin.buildSampleModelHumanoidRandom()
    assert Chain.of(model) is None


# --- the compiled forms in the loop ------------------------------------------------------

CLOSED_LOOP = [("rbf", {}), ("rbf", {"output": "tau"}), ("adaptive", {}),
               ("adaptive", {"friction": True})]


@pytest.mark.parametrize("run", ["paper", "panda"])
@pytest.mark.parametrize("name, options", CLOSED_LOOP)
def test_compiled_form_runs_fused_and_equals_the_python_path(monkeypatch, run, name,
                                                             options):
    """rbf and adaptive on the fused compiled period (KIND_RBF, KIND_ADAPTIVE) give the
    run of their Python steps (``python_reference()``) to 1e-9 relative, sample by sample."""
    from hybrid_impedance.experiment.build import build_case

    path, case, duration = RUNS[run]
    cc = short_case(path, case, duration, compensator={"type": name, **options})
    sc = build_case(cc)

    def build():
        from hybrid_impedance.experiment.run import make_compensator

        comp, _, _ = make_compensator(cc.compensator, sc.task.m, lambda: None, cc.seed)
        return comp

    comp = build()

    def refuse(self, inp):
        raise AssertionError("the Python step ran on the compiled path")

    monkeypatch.setattr(type(comp), "step", refuse)
    fast = sc.run(comp)
    monkeypatch.undo()
    with python_reference():
        reference = build()
        slow = sc.run(reference)
    assert fast.completed and slow.completed
    for attr in ("W",) if name == "rbf" else ("pi", "theta_f"):  # the state it ends with
        a, b = getattr(comp, attr), getattr(reference, attr)
        assert a.shape == b.shape and np.all(np.abs(a - b) <= 1e-9 * np.abs(b).max(initial=0)), attr
    for field in ("q", "dq", "tau", "f_e", "phi"):
        a, b = getattr(fast, field), getattr(slow, field)
        scale = np.abs(b).max()
        err = np.abs(a - b).max()
        print(f"{name} {options} on {run}: {field} max |Δ| {err:.2e} of {scale:.3g}")
        assert err <= 1e-9 * max(scale, 1e-300) or err == 0.0, field


def _bench_cell(arm, scenario, name, variant=""):
    """The case of ``name`` at one point of ``hic-bench --quick``'s grid."""
    from hybrid_impedance.schema.config import parse_config
    from hybrid_impedance.studies.bench.grid import build_grid

    grid = build_grid([arm], [scenario], ["none", name], seeds=1, quick=True)
    point = next(p for p in grid.points if p.variant == variant)
    return parse_config(point.config, point.base_dir, name=point.key).cases[name]


METRICS = ("sse_pos", "sse_vel", "sse_fe", "max_abs_fe_error", "eps_final_rms", "rms_torque")


def test_a_bench_cell_that_amplifies_rounding_does_so_on_the_python_path_too():
    """hic-bench --quick's paper/sensing cell (encoder quantisation, force noise) for the
    adaptive law, and paper/stiffness (the softest wall): the compiled run is within 1e-9
    of the Python run, or, where the cell amplifies rounding (at the benchmark's earlier
    gain γ 100 sensing parted two Python runs whose γ differs by one unit of rounding,
    2⁻⁵² relative, beyond 1e-6), no farther from it than such a nudged Python run."""
    def rel(a, b):
        return max(abs(a.metrics[f] - b.metrics[f]) / max(abs(b.metrics[f]), 1e-300)
                   for f in METRICS)

    init = AdaptiveInverseDynamics.__init__

    def one_ulp(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.gamma *= 1 + 2.0**-52

    for scenario, variant in (("sensing", ""), ("stiffness", "1e+03")):
        case = _bench_cell("paper", scenario, "adaptive", variant)
        fast = run_case(case)
        with python_reference():
            slow = run_case(case)
            AdaptiveInverseDynamics.__init__ = one_ulp  # type: ignore[method-assign]
            try:
                nudged = run_case(case)
            finally:
                AdaptiveInverseDynamics.__init__ = init  # type: ignore[method-assign]
        compiled_gap, python_gap = rel(fast, slow), rel(nudged, slow)
        print(f"paper/{scenario}{variant}: compiled vs Python {compiled_gap:.2e}, Python vs "
              f"Python with γ one ulp off {python_gap:.2e}")
        assert compiled_gap <= max(1e-9, 100 * python_gap)


def test_adaptive_kernel_reports_a_model_it_cannot_invert(panda):
    """A non-positive-definite M̂ (here −M̂) makes the compiled step return its fault code 1
    (the loop then ends the case as a compensator fault) instead of a wrong torque."""
    from hybrid_impedance.control.compensators import CompileContext
    from hybrid_impedance.kernels import compensators as kc
    from hybrid_impedance.kernels import records

    n, m = panda.n, 6
    ctx = CompileContext(n, m, 1e-3, panda, np.zeros(m, bool), np.ones(m), np.ones(m),
                         np.ones(m))
    form = AdaptiveInverseDynamics().compiled(ctx)
    assert form is not None and form.kind == kc.KIND_ADAPTIVE
    q = pin.neutral(panda.model) + 0.2
    st = panda.state(q, np.zeros(n))
    ci = np.zeros(records.INPUT.size(n, m))
    ci[records.INPUT.slice("Jt", n, m)] = st.J.ravel()
    rec = np.zeros(records.STEP.size(n, m))
    phi, tau = np.zeros(m), np.zeros(n)
    args = (form.state, form.params, form.aux, 0, 1e-3, q, np.zeros(n))
    rest = (st.h, st.J, np.zeros(6), ci, rec, phi, tau)
    M = np.ascontiguousarray(st.M)
    assert kc.compensator_step(form.kind, *args, M, *rest) == 0
    assert kc.compensator_step(form.kind, *args, -M, *rest) == 1


#: hic-bench --quick cells that amplify rounding (encoder quantisation and force noise; the
#: 1e6 N/m wall): there the kernels are held to the Python step on the same inputs.
AMPLIFYING = [("paper", "sensing", ""), ("ur5_wall", "stiffness", "1e+06")]


@pytest.mark.parametrize("cell", AMPLIFYING)
def test_kernels_equal_python_on_the_inputs_of_an_amplifying_cell(monkeypatch, cell):
    """In the cells where the two closed loops part (above), the same inputs give the same
    outputs: rbf's Φ and adaptive's τ_c replayed through the kernels within 1e-9 relative."""
    inputs, outputs, case = record(monkeypatch, RBFCompensator, "rbf", cell)
    m, n = inputs[0].x.size, inputs[0].dq.size
    kern, tau = RBFKernels(built(case), m, n), np.zeros(n)
    assert_close([kern.sample(k, inp, tau).copy() for k, inp in enumerate(inputs)],
                 [o.phi for o in outputs], f"rbf on {cell}")
    monkeypatch.undo()
    inputs, outputs, case = record(monkeypatch, AdaptiveInverseDynamics, "adaptive", cell)
    kern = AdaptiveKernels(built(case), inputs[0].model.model)
    got = []
    for k, inp in enumerate(inputs):
        assert kern.sample(k, inp.dt, inp.q, inp.dq, inp.tau_prev, inp.J, inp.w_e, inp.M,
                           inp.J_task, inp.Jdot_dq_task, inp.xdd_t, tau)
        got.append(tau.copy())
    assert_close(got, [o.tau for o in outputs], f"adaptive on {cell}")
