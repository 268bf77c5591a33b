"""The linear stability analysis of the sampled loop (hybrid_impedance.studies.margin).

The closed-form characteristic polynomial (eq ST1) is checked against the
eigenvalues of the ZOH model built independently with scipy.signal.cont2discrete,
its continuous limit against Routh–Hurwitz (eq ST3), the pure-spring case
against Jury's closed-form bounds (eq ST4), the impedance axis against its
own closed form (eq ST5), and the predicted sign against simulated runs on
either side of the boundary.
"""

import dataclasses

import numpy as np
import pytest
import scipy.signal

from hybrid_impedance.errors import ParameterError
from hybrid_impedance.studies.margin import (
    ForceAxis,
    ImpedanceAxis,
    MillsLockhorstContact,
    SpringDamperContact,
    characteristic_polynomial,
    continuous_polynomial,
    force_loop,
    impedance_loop,
    ml_continuous_polynomial,
    routh_hurwitz_stable,
    spring_wall_bounds,
    stability_margin,
)

PAPER_WALL = MillsLockhorstContact(1e4, 1e4, 100.0)


def _axis(**kw):
    base = dict(Md=2.5, Bd=50.0, kappa=1.5, mass=5.0, dt=1e-3, wall=PAPER_WALL)
    base.update(kw)
    return ForceAxis(**base)


def _cont2discrete_eigs(loop):
    """Eigenvalues of the sampled closed loop, built independently with scipy.signal."""
    n = len(loop.A)
    Ad, Bd, *_ = scipy.signal.cont2discrete((loop.A, loop.B, np.eye(n), np.zeros((n, 1))),
                                            loop.dt, method="zoh")
    return np.linalg.eigvals(Ad - Bd @ loop.K)


def _same_roots(a, b, tol):
    a, b = np.sort_complex(np.asarray(a)), np.sort_complex(np.asarray(b))
    return np.allclose(a, b, atol=tol, rtol=0)


WALLS = [PAPER_WALL, MillsLockhorstContact(1e6, 1e6, 1e4), MillsLockhorstContact(1e3, 5e3, 3.0),
         SpringDamperContact(1e5, 20.0), SpringDamperContact(2e6, 0.0)]


@pytest.mark.parametrize("wall", WALLS)
@pytest.mark.parametrize("Bd,kappa,mass,dt", [(50.0, 1.5, 5.0, 1e-3), (3000.0, 1.2, 5.0, 1e-3),
                                              (5.0, 0.8, 20.0, 2e-3), (400.0, 1.0, 1.0, 5e-4)])
def test_polynomial_roots_are_the_cont2discrete_eigenvalues(wall, Bd, kappa, mass, dt):
    loop = force_loop(_axis(Bd=Bd, kappa=kappa, mass=mass, dt=dt, wall=wall))
    roots = np.roots(characteristic_polynomial(loop))
    assert _same_roots(roots, _cont2discrete_eigs(loop), 1e-7)


@pytest.mark.parametrize("Bd,Kd,kappa,dt", [(50.0, 250.0, 1.5, 1e-3), (5e3, 250.0, 1.2, 1e-3),
                                            (1.0, 1e4, 0.7, 2e-3)])
def test_impedance_polynomial_closed_form(Bd, Kd, kappa, dt):
    """eq ST5: (z − 1)² + (κ/M_d) [K_d dt²/2 (z + 1) + B_d dt (z − 1)], and cont2discrete."""
    ax = ImpedanceAxis(Md=2.5, Bd=Bd, Kd=Kd, kappa=kappa, dt=dt)
    loop = impedance_loop(ax)
    P = characteristic_polynomial(loop)
    gK, gB = kappa * Kd / 2.5, kappa * Bd / 2.5
    expect = [1.0, -2 + gK * dt**2 / 2 + gB * dt, 1 + gK * dt**2 / 2 - gB * dt]
    assert np.allclose(P, expect, rtol=1e-12, atol=1e-12)
    assert _same_roots(np.roots(P), _cont2discrete_eigs(loop), 1e-7)
    # Jury: stable iff gB dt < 2 + gK dt²/2 and gB dt > gK dt²/2 and gB dt < 2
    jury = gK * dt**2 / 2 < gB * dt < 2
    assert (stability_margin(_axis(), ax).impedance_margin > 0) == jury


def test_ml_continuous_polynomial_closed_form():
    """eq ST3 against det(sI − A + BK) of the same loop with a continuous controller."""
    for wall in WALLS[:3]:
        for Bd in (50.0, -3.0, 2000.0):
            ax = _axis(Bd=Bd, wall=wall)
            assert np.allclose(ml_continuous_polynomial(ax), continuous_polynomial(force_loop(ax)),
                               rtol=1e-9)


@pytest.mark.parametrize("Bd", [-400.0, -100.0, -20.0, -1.0, 1.0, 50.0, 500.0])
@pytest.mark.parametrize("kappa", [0.5, 1.5, -0.3])
def test_continuous_limit_agrees_with_routh_hurwitz(Bd, kappa):
    """As dt → 0 the sampled roots are e^{s dt} of the continuous roots, and the sign of
    the margin is Routh–Hurwitz's verdict on eq ST3."""
    ax = _axis(Bd=Bd, kappa=kappa, dt=1e-5)
    s_c = np.roots(ml_continuous_polynomial(ax))
    z = np.roots(characteristic_polynomial(force_loop(ax)))
    assert _same_roots(np.log(z.astype(complex)) / ax.dt, s_c, 2e-2 * np.max(np.abs(s_c)))
    rh = routh_hurwitz_stable(ml_continuous_polynomial(ax))
    assert rh == bool(np.all(s_c.real < 0))
    assert (stability_margin(ax).force_margin > 0) == rh


def test_routh_hurwitz_on_known_polynomials():
    assert routh_hurwitz_stable([1, 6, 11, 6])          # (s+1)(s+2)(s+3)
    assert not routh_hurwitz_stable([1, 0, 1])          # ±i
    assert not routh_hurwitz_stable([1, -1, 2])
    assert not routh_hurwitz_stable([1, 1, 1, 5])       # a2 a1 < a3 a0
    assert routh_hurwitz_stable([2, 3])


@pytest.mark.parametrize("K,mass,kappa", [(2e6, 5.0, 1.5), (2e5, 5.0, 1.2), (1e6, 1.0, 0.8)])
def test_spring_wall_jury_bounds(K, mass, kappa):
    """eq ST4: the margin changes sign exactly at the closed-form B_d bounds."""
    ax = _axis(wall=SpringDamperContact(K, 0.0), mass=mass, kappa=kappa)
    b = spring_wall_bounds(ax)
    lo, hi = 0.02 * abs(b.Bd_low), 0.02 * abs(b.Bd_high)
    for Bd, stable in [(b.Bd_low - lo, False), (b.Bd_low + lo, True),
                       (b.Bd_high - hi, True), (b.Bd_high + hi, False)]:
        a = dataclasses.replace(ax, Bd=Bd)
        assert (stability_margin(a).force_margin > 0) == stable == spring_wall_bounds(a).stable


def test_bad_parameters_name_them():
    with pytest.raises(ParameterError, match="mass"):
        force_loop(_axis(mass=0.0))
    with pytest.raises(ParameterError, match="Ke2"):
        force_loop(_axis(wall=MillsLockhorstContact(1e4, -1.0, 100.0)))
    with pytest.raises(ParameterError, match="dt"):
        force_loop(_axis(dt=float("nan")))


# --------------------------------------------------------------------------- simulation


def _sim_point(paper_cfg, Ke, ratio, scale):
    """The without-NN case holding its start pose on a wall of stiffness Ke, with
    B_d = ratio · 2√(M_d K_e1) and the model scaled by ``scale`` (as sweep_stability.yaml)."""
    import copy

    from hybrid_impedance.experiment.run import run_case
    from hybrid_impedance.schema.config import parse_config
    from hybrid_impedance.studies.stability import case_stability

    from .conftest import PAPER, PUMA

    raw = copy.deepcopy(paper_cfg.raw)
    raw.pop("cases"), raw.pop("compare")
    raw["robot"]["urdf"] = str(PUMA)
    raw["wall"].update(Ke1=Ke, Ke2=Ke, Be=Ke / 100)
    raw["task"]["Bd"] = [ratio * 2 * np.sqrt(2.5 * Ke), 50.0]
    raw["estimate"] = dict(mass_scale=scale, com_scale=scale, inertia_scale=scale)
    raw["simulation"]["duration"] = 0.6
    raw["task"]["force"]["duration"] = 0.01
    raw["task"]["motion"]["end"]["position"] = raw["task"]["start"]["position"]
    case = parse_config(raw, PAPER.parent).cases["default"]
    run = run_case(case)
    status = "ok" if run.result.fault is None else "fault"
    return case_stability(case), dict(run.metrics, status=status)


@pytest.mark.parametrize("Ke,ratio,scale,stable", [
    (1e6, 0.03, 1.5, False), (1e6, 0.3, 1.5, True),   # the lower boundary: too little damping
    (1e5, 1.0, 1.0, True), (1e5, 10.0, 1.0, False),   # the upper one: κ B_d dt / M_d ≈ 2
])
def test_margin_sign_agrees_with_simulation(paper_cfg, Ke, ratio, scale, stable):
    from hybrid_impedance.studies.stability_map import classify

    pred, m = _sim_point(paper_cfg, Ke, ratio, scale)
    assert (pred.margin > 0) == stable == classify(m)
