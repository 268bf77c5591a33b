"""Figures: helpers with known answers, and every figure on a task that is not the paper's."""

import numpy as np
import pytest
from PIL import Image

from hybrid_impedance.simulation.loop import SimulationResult
from hybrid_impedance.viz import figures, summary


def _synthetic(rng, N=400, n=7, axes=("z", "x", "ry"), force=(True, False, False),
               contact_from=0.3) -> SimulationResult:
    """A made-up run: 3 task axes (one rotational), 7 joints, contact made at 0.3 s."""
    t = np.arange(N) * 1e-3
    m = len(axes)

    def arr(*shape):
        return rng.normal(size=(N, *shape)) * 1e-3
    f_d = np.outer(np.linspace(0, 5, N), np.array(force, float))
    f_e = f_d + arr(m)
    f_e[t < contact_from] = 0.0
    return SimulationResult(
        axes=tuple(axes), force_mask=np.array(force), t=t, q=arr(n), dq=arr(n), ddq=arr(n),
        tau=arr(n) * 1e4, tau_friction=arr(n), tau_contact=arr(n), p_world=arr(3),
        p_ref=arr(3), x=arr(m), x_ref=arr(m), dx=arr(m), dx_ref=arr(m), e=arr(m), de=arr(m),
        xdd_t=arr(m), phi=arr(m), eps=arr(m), x_t=arr(m), f_e=f_e, f_d=f_d,
        f_contact=np.abs(f_e[:, 0]), penetration=arr(), env_state=arr(1), sigma_min=arr(),
        damping=arr(), events=[])


def test_no_contact_spans():
    t = np.arange(8) * 0.5
    f = np.array([0, 0, 1, 1, 0, 0, 0, 2.0])
    assert figures._no_contact_spans(t, f) == [(0.0, 1.0), (2.0, 3.5)]
    assert figures._no_contact_spans(t, np.ones(8)) == []
    assert figures._no_contact_spans(t, np.zeros(8)) == [(0.0, 3.5)]


@pytest.mark.parametrize("values,unit,factor,label", [
    ([1.5], "m", 1.0, "m"), ([0.43], "m", 1e3, "mm"), ([0.02, -0.001], "m", 1e3, "mm"),
    ([-5.4e-5], "m", 1e6, "µm"),
    ([0.15], "N", 1e3, "mN"), ([8.4], "N", 1.0, "N"), ([3e-4], "rad", 1e3, "mrad"),
    ([0.003], "m/s²", 1.0, "m/s²"),
])
def test_si_prefix(values, unit, factor, label):
    k, u = figures._si(np.array(values), unit)
    assert k == pytest.approx(factor) and u == label


@pytest.mark.parametrize("v,text", [(1.121, "1.12"), (1060.0, "1060"), (1.3e6, "1.3×10⁶"),
                                    (8.6e-7, "8.6×10⁻⁷"), (0.002, "2×10⁻³"), (0.05, "0.05"),
                                    (0.0, "0")])
def test_number_format(v, text):
    assert summary._fmt(v) == text


def _not_blank(path):
    img = np.asarray(Image.open(path).convert("L"), dtype=float)
    assert img.shape[0] > 300 and img.shape[1] > 600
    assert img.std() > 10  # lines and text on a white page, not an empty canvas


def test_all_figures_on_a_general_task(tmp_path, rng):
    """7 joints, a rotational impedance axis, three cases: nothing assumes the paper's task."""
    runs = {f"case{i}": _synthetic(rng) for i in range(3)}
    paths = []
    for name, r in runs.items():
        paths += figures.case_figures(r, name, tmp_path)
    paths += figures.comparison_figures(runs, tmp_path)
    metrics = {n: {"sse_pos": 1e-3 * (i + 1), "sse_vel": 0.1, "sse_fe": 10.0 ** i}
               for i, n in enumerate(runs)}
    paths.append(summary.summary_figure(metrics, tmp_path, {"case1": {"sse_pos": 2e-3}}))
    names = {p.name for p in paths}
    assert {"case0_positions.png", "case2_errors.png", "compare_cases.png",
            "compare_errors_log.png", "sse_summary.png"} <= names
    for p in paths:
        _not_blank(p)
    assert not list(tmp_path.glob(".*.tmp.png"))  # written atomically


def test_comparison_skips_cases_of_another_task(tmp_path, rng):
    runs = {"a": _synthetic(rng), "b": _synthetic(rng, axes=("z", "x"), force=(True, False))}
    paths = figures.comparison_figures(runs, tmp_path)
    assert [p.name for p in paths] == ["compare_cases.png", "compare_errors_log.png"]


def test_figures_drawn_in_parallel_are_the_files_drawn_one_by_one(tmp_path, rng):
    """write_figures with two processes writes exactly the serial files (and a faulted run's
    logs, whose SimulationFault pickles, go through)."""
    import pickle

    from hybrid_impedance.errors import SimulationFault

    fault = SimulationFault("torque_limit", 0.25, "over the limit", {"joint": "j1"})
    back = pickle.loads(pickle.dumps(fault))
    assert (back.kind, back.time, back.values, str(back)) == \
        (fault.kind, fault.time, fault.values, str(fault))
    runs = {"a": _synthetic(rng), "b": _synthetic(rng)}
    runs["b"].fault = fault
    metrics = {c: {"sse_pos": 1.0 + i, "sse_vel": 2.0, "sse_fe": 3.0} for i, c in enumerate(runs)}
    files = {}
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        figures.write_figures(runs, metrics, out, jobs=jobs)
        files[jobs] = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
    assert len(files[1]) == 11 and files[1] == files[2]
