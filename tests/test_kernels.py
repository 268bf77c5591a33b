"""The compiled kernels against independent plain computations of the same equations.

Pinocchio's own algorithms (``rnea``, ``aba``), numpy's LAPACK (SVD, Cholesky,
solve) and a plain numpy RK4 are the references; the compiled loop is checked
against the loop through the plant protocol, and the kernels run as plain
Python (``NUMBA_DISABLE_JIT=1``) against their compiled selves.
"""

import copy
import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from hybrid_impedance.control.compensators import (
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
    python_reference,
)
from hybrid_impedance.control.controller import (
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
)
from hybrid_impedance.control.task import TaskSpace, frame_from_normal
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.kernels import linalg as kl
from hybrid_impedance.plants import PinocchioPlant, integrate_stacked
from hybrid_impedance.plants.environments import NO_FORCE, KelvinVoigtWall, MillsLockhorstWall
from hybrid_impedance.robot.model import Friction

from .conftest import PAPER, ROOT, short_case

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


# -- small linear algebra ---------------------------------------------------------


def test_jacobi_svd_matches_lapack(rng):
    for trial in range(200):
        m = int(rng.integers(1, 7))
        n = int(rng.integers(m, 13))
        A = rng.normal(size=(m, n))
        if trial % 4 == 0 and m > 1:  # nearly rank-deficient
            A[-1] = 2.0 * A[0] + 1e-10 * rng.normal(size=n)
        U, s, Vt = np.empty((m, m)), np.empty(m), np.empty((m, n))
        kl.row_svd(A, U, s, Vt)
        ref = np.linalg.svd(A, compute_uv=False)
        assert np.allclose(s, ref, rtol=1e-12, atol=1e-13 * ref[0])
        assert np.allclose(U @ np.diag(s) @ Vt, A, atol=1e-13 * ref[0])
        assert np.allclose(U.T @ U, np.eye(m), atol=1e-13)
        big = s > 1e-8 * ref[0]
        assert np.allclose(Vt[big] @ Vt[big].T, np.eye(int(big.sum())), atol=1e-12)


def _textbook_row_svd(A):
    """The one-sided Jacobi SVD as it was written before the row-norm cache (plain Python)."""
    m, n = A.shape
    W, U = [list(map(float, r)) for r in A], [[float(i == j) for j in range(m)] for i in range(m)]
    for _ in range(60):
        rotated = False
        for a in range(m - 1):
            for b in range(a + 1, m):
                al = be = ga = 0.0
                for k in range(n):
                    al += W[a][k] * W[a][k]
                    be += W[b][k] * W[b][k]
                    ga += W[a][k] * W[b][k]
                if abs(ga) <= 1e-15 * np.sqrt(al * be) or ga == 0.0:
                    continue
                rotated = True
                zeta = (be - al) / (2.0 * ga)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for k in range(n):
                    wa, wb = W[a][k], W[b][k]
                    W[a][k], W[b][k] = c * wa - sn * wb, sn * wa + c * wb
                for k in range(m):
                    ua, ub = U[k][a], U[k][b]
                    U[k][a], U[k][b] = c * ua - sn * ub, sn * ua + c * ub
        if not rotated:
            break
    norms = []
    for i in range(m):
        acc = 0.0
        for k in range(n):
            acc += W[i][k] * W[i][k]
        norms.append(float(np.sqrt(acc)))
    order = sorted(range(m), key=lambda i: (-norms[i], i))
    s = np.array([norms[i] for i in order])
    Uo = np.array([[U[k][i] for i in order] for k in range(m)])
    Vt = np.array([[W[i][k] / norms[i] if norms[i] > 0.0 else 0.0 for k in range(n)]
                   for i in order])
    return Uo, s, Vt


def test_jacobi_svd_is_the_textbook_rotation_sequence_bit_for_bit(rng):
    # the row-norm cache and the values-only form (the control step's) change no bit
    for trial in range(60):
        m = int(rng.integers(1, 7))
        n = int(rng.integers(m, 9))
        A = rng.normal(size=(m, n))
        if trial % 3 == 0 and m > 1:
            A[-1] = 2.0 * A[0] + 1e-10 * rng.normal(size=n)
        U, s, Vt = np.empty((m, m)), np.empty(m), np.empty((m, n))
        kl.row_svd(A, U, s, Vt)
        U_ref, s_ref, Vt_ref = _textbook_row_svd(A)
        assert np.array_equal(s, s_ref) and np.array_equal(U, U_ref)
        assert np.array_equal(Vt, Vt_ref)
        s_only = np.full(m, np.nan)
        kl.row_svd_into(A, np.empty((m, m)), s_only, np.empty((m, n)), np.empty((m, n)),
                        np.empty(m), np.empty((m, m)), False)
        assert np.array_equal(s_only, s)


def test_field_is_part_of_the_offsets(rng):
    from hybrid_impedance.kernels.control import CONTROL
    from hybrid_impedance.kernels.layout import field, part, start
    for n, m in ((2, 2), (7, 6), (12, 3)):
        a = rng.normal(size=CONTROL.size(n, m))
        o = CONTROL.offsets(n, m)
        for i in range(len(CONTROL.names)):
            assert start(CONTROL.spec, i, n, m) == o[i]
            assert np.array_equal(field(a, CONTROL.spec, i, n, m), part(a, o, i))


def test_cholesky_and_its_solve_match_numpy(rng):
    for n in (1, 2, 5, 12):
        B = rng.normal(size=(n, n))
        A = B @ B.T + n * np.eye(n)
        L = np.empty((n, n))
        assert kl.cholesky(A, L)
        assert np.allclose(L, np.linalg.cholesky(A), rtol=1e-13, atol=1e-13)
        b = rng.normal(size=n)
        x = np.empty(n)
        kl.cholesky_solve(L, b, x)
        assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-12, atol=1e-13)
    assert not kl.cholesky(np.array([[1.0, 2.0], [2.0, 1.0]]), np.empty((2, 2)))


# -- the plant --------------------------------------------------------------------


def test_friction_kernel_is_the_closed_form(rng):
    b, c, vs = np.array([0.5, 2.0, 0.0]), np.array([0.3, 0.0, 1.5]), 0.02
    f = Friction(b, c, vs)
    for _ in range(20):
        v = rng.normal(scale=0.1, size=3)
        assert np.allclose(f.torque(v), b * v + c * np.tanh(v / vs), rtol=1e-14, atol=0)
        d, g = f.torque_and_slope(v)
        assert np.allclose(g, b + c / vs / np.cosh(v / vs) ** 2, rtol=1e-12)


def _numpy_rk4(plant: PinocchioPlant, y, tau, h):
    """A plain RK4 of eq 1: aba with τ − d + J_linᵀ F, the wall's eq 8–9, all in numpy."""
    robot, wall, fr = plant.robot, plant.environment, plant.friction
    n = robot.n

    def f(y):
        q, v, s = y[:n], y[n:2 * n], y[2 * n:]
        J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.tool_id, LWA)[:3]
        p = robot.data.oMf[robot.tool_id].translation
        delta = float(wall.normal @ wall.point - wall.normal @ p)
        F, ds = np.zeros(3), np.array([-wall.Ke2 / wall.Be * s[0]])
        if delta > 0:
            fn = (wall.Ke1 + wall.Ke2) * delta - wall.Ke2 * s[0]
            ds = np.array([wall.Ke2 / wall.Be * (delta - s[0])])
            F = max(fn, 0.0) * wall.normal
        d = np.asarray(fr.viscous) * v + np.asarray(fr.coulomb) * np.tanh(v / fr.smoothing_velocity)
        a = pin.aba(robot.model, robot.data, q, v, tau - d + J.T @ F)
        return np.concatenate([v, a, ds])

    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + h / 6.0 * (k1 + 2 * (k2 + k3) + k4)


def test_compiled_rk4_step_matches_a_plain_numpy_rk4(puma, rng):
    wall = MillsLockhorstWall(np.array([0.0, 0.0, 0.3]), np.array([0.0, 0.0, -1.0]),
                              1e4, 1e4, 100.0)
    plant = PinocchioPlant(puma, Friction([0.4, 0.3], [0.5, 0.2], 0.05), wall)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 2)
        y = np.concatenate([q, rng.normal(size=2), [rng.uniform(0, 1e-3)]])
        tau = rng.normal(scale=5.0, size=2)
        got = integrate_stacked(plant, y, tau, 1e-3, 1, "rk4")
        ref = _numpy_rk4(plant, y, tau, 1e-3)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-15)
        got_euler = integrate_stacked(plant, y, tau, 1e-3, 1, "euler")
        assert not np.allclose(got_euler, ref, rtol=1e-12, atol=1e-15)


def test_kelvin_voigt_wall_kernel_is_the_closed_form():
    wall = KelvinVoigtWall(np.zeros(3), np.array([1.0, 0.0, 0.0]), K=1e4, B=50.0, offset=0.002)
    F, ds = wall.force_and_rate(np.array([-0.001, 0.2, 0.1]), np.array([-0.3, 1.0, 0.0]),
                                np.zeros(0))
    assert ds.size == 0
    assert np.allclose(F, [1e4 * 0.003 + 50.0 * 0.3, 0, 0], rtol=1e-14)


# -- the controller -----------------------------------------------------------------


def _controller(robot, axes, nullspace=False):
    est = robot.perturbed(1.2, 1.1, 0.9)
    task = TaskSpace(frame_from_normal([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), np.zeros(3),
                     axes[:1], axes[1:])
    m = task.m
    gains = ImpedanceGains(np.full(m, 2.0), np.full(m, 60.0), np.full(m, 400.0))
    ns = NullspaceGains(pin.neutral(robot.model), np.full(robot.n, 10.0),
                        np.full(robot.n, 2.0)) if nullspace else None
    return HybridImpedanceController(est, task, gains, NoCompensator(m), 1e-3, nullspace=ns)


@pytest.mark.parametrize("arm_name,axes", [("ur5", ("z", "x", "y", "rx", "ry", "rz")),
                                           ("panda", ("z", "x", "y", "rx", "ry", "rz"))])
def test_commanded_torque_gives_the_commanded_task_acceleration(arm_name, axes, request, rng):
    """Forward dynamics of the estimate (pin.aba) under the step's τ − Jᵀw_e reaches
    J_t q̈ + J̇_t q̇ = ẍ_t + Φ; on the square arm τ equals pin.rnea of that q̈; on the
    redundant one the posture torque adds no task acceleration."""
    robot = request.getfixturevalue(arm_name)
    c = _controller(robot, axes, nullspace=robot.n > len(axes))
    est, task = c.model, c.task
    checked = 0
    while checked < 10:
        q = pin.randomConfiguration(est.model) * 0.5
        dq = rng.normal(scale=0.3, size=est.n)
        st = est.state(q, dq)
        c.reset(st)
        w_e = np.concatenate([rng.normal(size=3), np.zeros(3)])
        T = pin.SE3.Random()
        out = c.step(st, T.translation, T.rotation, rng.normal(size=6), rng.normal(size=6),
                     rng.normal(size=task.m), w_e)
        if out.damping > 0:  # near a singularity the damped inverse trades accuracy
            continue
        checked += 1
        J_t = task.project(st.J)
        ddq = pin.aba(est.model, est.data, q, dq, out.tau - st.J.T @ w_e)
        assert np.allclose(J_t @ ddq + task.project(st.Jdot_dq), out.xdd_t + out.phi,
                           rtol=1e-8, atol=1e-8)
        if robot.n == task.m:
            rnea = pin.rnea(est.model, est.data, q, dq, ddq) + st.J.T @ w_e
            assert np.allclose(out.tau, rnea, rtol=1e-9, atol=1e-9)


def test_network_fit_matches_per_sample_steps(rng):
    """The compiled off-line fit is the on-line update visited in the same order."""
    w = NetworkWeights.random(2, 6, rng)
    X, target = rng.normal(size=(50, 6)), rng.normal(size=(50, 2))
    fitted = NeuralCompensator(w, 0.05, 0.7)
    losses = fitted.fit(X, target, 3, np.random.default_rng(9))
    manual = NeuralCompensator(w, 0.05, 0.7)
    order = np.random.default_rng(9)
    for e in range(3):
        phi = manual.forward(X)[1]
        assert losses[e] == pytest.approx(0.5 * np.mean(np.sum((target - phi) ** 2, 1)),
                                          rel=1e-12)
        for i in order.permutation(50):
            A1, phi_i = manual.forward(X[i])
            manual._X[:], manual._A1[:] = X[i], A1
            manual.update(target[i] - phi_i)
    assert np.allclose(fitted.theta, manual.theta, rtol=1e-13, atol=1e-15)


# -- live views of pin.Data --------------------------------------------------------


def test_live_views_follow_pinocchio_and_are_never_copied(puma):
    st = puma.state(np.array([0.3, 0.5]), np.array([0.1, -0.2]), copy=False)
    p_then = st.p_world_tool.copy()
    puma.state(np.array([1.0, -0.4]), np.zeros(2), copy=False)
    assert not np.allclose(st.p_world_tool, p_then)  # a live view moved with the data
    assert np.array_equal(st.p_world_tool, puma.data.oMf[puma.tool_id].translation)
    for clone in (copy.deepcopy(puma), pickle.loads(pickle.dumps(puma))):
        q = np.array([0.7, 0.1])
        a, b = clone.state(q, np.zeros(2)), puma.state(q, np.zeros(2))
        assert np.array_equal(a.p_world_tool, b.p_world_tool) and np.array_equal(a.M, b.M)
    wall = MillsLockhorstWall(np.zeros(3), np.array([0.0, 0.0, 1.0]), 1e4, 1e4, 100.0)
    plant = PinocchioPlant(puma, Friction.none(2), wall)
    twin = pickle.loads(pickle.dumps(plant))
    for p in (plant, twin):
        p.reset(np.array([0.2, 0.9]), np.zeros(2))
    assert np.array_equal(plant.sense().penetration, twin.sense().penetration)


# -- the loops ----------------------------------------------------------------------


def python_copy(nn: NeuralCompensator) -> NeuralCompensator:
    """A copy of the network for a run on the Python path (under ``python_reference()``)."""
    return NeuralCompensator(nn.initial_weights, nn.eta, nn.alpha, nn.learning)


def _case_runs(path, case, duration):
    from hybrid_impedance.experiment.run import make_compensator

    cc = short_case(path, case, duration)
    sc = build_case(cc)
    nn, _, _ = make_compensator(cc.compensator, sc.task.m,
                                lambda: sc.run(NoCompensator(sc.task.m)), cc.seed)
    fast = sc.run(nn)
    with python_reference():  # the network's Python step: the loop takes the plant protocol
        slow = sc.run(python_copy(nn))
    return fast, slow


@pytest.mark.parametrize("path", [PAPER, ROOT / "configs" / "panda_wall.yaml"])
def test_compiled_loop_equals_the_protocol_loop(path):
    fast, slow = _case_runs(path, "with_nn", 0.4)
    assert fast.completed and slow.completed
    for name in ("q", "dq", "ddq", "tau", "f_e", "x_t", "phi", "eps", "sigma_min",
                 "env_state", "tau_contact", "penetration"):
        assert np.allclose(getattr(fast, name), getattr(slow, name), rtol=1e-12, atol=1e-12,
                           equal_nan=True), name
    assert [(e.t, e.kind) for e in fast.events] == [(e.t, e.kind) for e in slow.events]


@pytest.mark.parametrize("integrator, substeps", [("rk4", 3), ("euler", 2)])
def test_compiled_period_with_substeps_equals_the_protocol_period(integrator, substeps):
    """The fused period closes every substep and stage as plant.advance does."""
    from hybrid_impedance.plants import PinocchioPlant as Plant

    cc = short_case(PAPER, "with_nn", 0.3)
    sc = build_case(cc)
    p = sc.plant
    sc.plant = Plant(p.robot, p.friction, p.environment, substeps, integrator)
    nn = NeuralCompensator(NetworkWeights.random(2, 10, np.random.default_rng(3)), 0.08, 0.8)
    fast = sc.run(nn)
    with python_reference():
        slow = sc.run(python_copy(nn))
    assert sc.plant.compiled(sc.dt) is not None and fast.completed and slow.completed
    for name in ("q", "dq", "ddq", "tau", "tau_friction", "f_e", "eps", "env_state"):
        assert np.allclose(getattr(fast, name), getattr(slow, name), rtol=1e-12, atol=1e-12,
                           equal_nan=True), name


@pytest.mark.parametrize("kind", ["torque_limit", "velocity_limit", "torque_saturated"])
def test_compiled_period_faults_like_the_protocol_period(kind):
    """Both periods stop (or saturate) at the same sample with the same fault."""
    from hybrid_impedance.simulation.limits import JointLimits
    from hybrid_impedance.simulation.loop import simulate

    sc = build_case(short_case(PAPER, "with_nn", 0.2))
    if kind == "velocity_limit":
        lim = JointLimits("q_1 q_2".split(), ("rad",) * 2, np.full(2, -np.inf),
                          np.full(2, np.inf), np.full(2, 0.02), np.full(2, np.inf),
                          np.full(2, np.inf))
    else:
        lim = JointLimits.unbounded(2, None, np.array([60.0, 13.0]),
                                    "stop" if kind == "torque_limit" else "saturate")
    nn = NeuralCompensator(NetworkWeights.random(2, 10, np.random.default_rng(3)), 0.08, 0.8)
    fast = simulate(sc.plant, sc.controller(nn), sc.reference, sc.q0, limits=lim)
    with python_reference():
        slow = simulate(sc.plant, sc.controller(python_copy(nn)), sc.reference, sc.q0,
                        limits=lim)
    assert len(fast) == len(slow) and fast.completed == slow.completed == (kind ==
                                                                           "torque_saturated")
    if kind != "torque_saturated":
        assert fast.fault.kind == slow.fault.kind == kind
        assert fast.fault.time == slow.fault.time
        assert (fast.fault.time > 0) == (kind == "velocity_limit")  # torque: at the start
        a, b = fast.events[-1].values, slow.events[-1].values
        assert a.keys() == b.keys() and np.allclose(a["q"], b["q"], rtol=1e-12)
    assert [(e.t, e.kind) for e in fast.events] == [(e.t, e.kind) for e in slow.events]
    assert np.allclose(fast.tau, slow.tau, rtol=1e-12, atol=1e-12, equal_nan=True)


def test_simulation_reads_no_private_member_of_another_object():
    """simulation/ uses the public API of the plants, the controller and the kernels."""
    import ast

    for path in sorted((ROOT / "hybrid_impedance" / "simulation").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") \
                    and not node.attr.startswith("__"):
                assert isinstance(node.value, ast.Name) and node.value.id in ("self", "np"), \
                    f"{path.name}:{node.lineno}: .{node.attr}"
            if isinstance(node, ast.ImportFrom) and node.level:
                assert not any(a.name.startswith("_") for a in node.names), \
                    f"{path.name}:{node.lineno}: imports a private name"


_NOJIT = """
import json, sys
import numpy as np
sys.path.insert(0, {root!r})
from tests.conftest import short_case, PAPER
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.control.compensators import NetworkWeights, NeuralCompensator
sc = build_case(short_case(PAPER, "with_nn", 0.15))
nn = NeuralCompensator(NetworkWeights.random(2, 10, np.random.default_rng(3)), 0.08, 0.8)
r = sc.run(nn)
print(json.dumps({{"q": r.q.tolist(), "tau": r.tau.tolist(), "f_e": r.f_e.tolist()}}))
"""


def test_kernels_as_plain_python_give_the_compiled_physics(tmp_path):
    """NUMBA_DISABLE_JIT=1 runs every kernel as Python: the same run, to rounding."""
    script = _NOJIT.format(root=str(ROOT))
    runs = {}
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                              text=True, timeout=600, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        runs[jit] = json.loads(proc.stdout)
    for key in ("q", "tau", "f_e"):
        assert np.allclose(runs["0"][key], runs["1"][key], rtol=1e-10, atol=1e-10), key


class PythonWall(MillsLockhorstWall):
    """The Mills–Lockhorst wall called from Python in every stage (no compiled parameters)."""

    def kernel_params(self):
        return None


def test_python_environment_gives_the_compiled_walls_physics(puma, rng):
    """A wall written in Python goes through the plant's Python path (its force at each
    stage's full state); the RK4 step equals the compiled wall's."""
    args = (np.array([0.0, 0.0, 0.3]), np.array([0.0, 0.0, -1.0]), 1e4, 1e4, 100.0)
    fr = Friction([0.4, 0.3], [0.5, 0.2], 0.05)
    compiled = PinocchioPlant(puma, fr, MillsLockhorstWall(*args))
    python = PinocchioPlant(puma, fr, PythonWall(*args))
    assert python.compiled(1e-3) is None and compiled.compiled(1e-3) is not None
    touched = 0
    for _ in range(20):
        y = np.concatenate([rng.uniform(-1.5, 1.5, 2), rng.normal(size=2),
                            [rng.uniform(0, 1e-3)]])
        tau = rng.normal(scale=5.0, size=2)
        a = integrate_stacked(compiled, y, tau, 1e-3, 1, "rk4")
        b = integrate_stacked(python, y, tau, 1e-3, 1, "rk4")
        assert np.allclose(a, b, rtol=1e-13, atol=1e-15)
        touched += compiled.contact(y[:2], y[2:4], y[4:])[0] is not NO_FORCE
    assert touched  # some states are in contact


@pytest.mark.parametrize("path", [PAPER, ROOT / "configs" / "panda_wall.yaml"])
def test_step_on_live_views_equals_the_step_on_copies(path):
    # control_step_live (M̂, ĥ, p from the controller's table) and control_step_at (passed)
    # are the same step: two controllers stepped on the same replayed states, bit for bit
    from hybrid_impedance.control.compensators import NetworkWeights

    sc = build_case(short_case(path, "with_nn", 0.1))
    log = sc.run(NoCompensator(sc.task.m))
    rng = np.random.default_rng(3)
    weights = NetworkWeights.random(sc.task.m, 6, rng)
    live, copied = (sc.controller(NeuralCompensator(weights, 0.05, 0.8)) for _ in range(2))
    ref = sc.reference
    outs = []
    for ctl in (live, copied):
        est, rec = ctl.model, np.empty((len(log), ctl.record_size))
        ctl.reset(est.state(log.q[0], log.dq[0]))
        for k in range(len(log)):
            row = np.concatenate([ref.p[k], ref.v[k], ref.a[k], ref.f_d[k]])
            st = est.state(log.q[k], log.dq[k], copy=ctl is copied)
            assert (st.M is ctl._live[0]) == (ctl is live)
            ctl.step_into(rec[k], st, row, ref.R[k], np.zeros(6))
        outs.append(rec)
    assert np.array_equal(outs[0], outs[1])
