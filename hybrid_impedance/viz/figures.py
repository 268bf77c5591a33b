"""Figures of a run: the paper's Figures 6–11 per case, and the cases side by side.

:mod:`.summary` has Table 1 and the sweep's figure. Imports
matplotlib (Agg backend); opt-in — the simulation never imports this module.

Conventions follow the paper's: actual values solid, references dash-dotted;
the first task axis solid, the second dash-dotted. Every axis carries its
quantity and unit; small quantities are shown in mm, µm, mN, ... so that tick
labels stay readable.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..simulation.loop import SimulationResult  # noqa: E402
from .style import CASE_COLORS, RC_PARAMS, save_figure  # noqa: E402

_AXIS_STYLES = ["-", "-.", "--", ":", (0, (5, 1, 1, 1, 1, 1))]
_PREFIXES = [(1.0, ""), (1e-3, "m"), (1e-6, "µ"), (1e-9, "n")]


def _si(values: np.ndarray, unit: str) -> tuple[float, str]:
    """(factor, unit label) that brings the largest |value| to [1, 1000) — m → mm → µm."""
    if unit in ("rad", "N·m", "m/s²", "rad/s²"):
        prefixes = [(1.0, ""), (1e-3, "m")] if unit != "m/s²" else [(1.0, "")]
    else:
        prefixes = _PREFIXES
    v = np.asarray(values, dtype=float)
    big = float(np.nanmax(np.abs(v))) if v.size and np.any(np.isfinite(v)) else 0.0
    for scale, p in prefixes:
        if big >= scale * 0.999 or scale == prefixes[-1][0]:
            return 1.0 / scale, p + unit
    return 1.0, unit


def _unit(axis: str, kind: str) -> str:
    rot = axis.startswith("r")
    return {"pos": "rad" if rot else "m", "force": "N·m" if rot else "N",
            "acc": "rad/s²" if rot else "m/s²"}[kind]


def _no_contact_spans(t: np.ndarray, f: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals where the contact force is zero (the tool left the surface)."""
    off = ~(np.abs(f) > 0)
    spans, k, n = [], 0, len(t)
    while k < n:
        if off[k]:
            k0 = k
            while k < n and off[k]:
                k += 1
            spans.append((float(t[k0]), float(t[min(k, n - 1)])))
        k += 1
    return spans


def _shade_no_contact(ax, spans, label: bool = True) -> None:
    for i, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color="#f5b7b1", alpha=0.45, lw=0,
                   label="no contact (f_e = 0)" if (label and i == 0) else None)


def _finish(fig, axs, title: str) -> None:
    fig.suptitle(title, fontsize=10.5, y=0.995)
    for ax in np.ravel(axs):
        ax.margins(x=0.01)
    fig.align_ylabels(np.ravel(axs))
    fig.tight_layout()


def case_figures(r: SimulationResult, name: str, outdir: str | os.PathLike) -> list[Path]:
    """Write the four figures of one case; returns their paths.

    * ``<name>_positions.png`` — reference and actual task coordinates (Fig. 6 top).
    * ``<name>_eps_phi.png`` — training signal ε and network output Φ, and |ε|
      on a log scale (Fig. 6 bottom, Fig. 9).
    * ``<name>_force_torque.png`` — f_d and f_e, joint torques τ (Figs. 7, 10).
    * ``<name>_errors.png`` — force error e_f and coordinate error (Figs. 8, 11).

    Args:
        r: the run's logs (N samples, m task axes, n joints).
        name: the case name (titles and file names).
        outdir: folder to write into (created).
    """
    out = Path(outdir)
    with plt.rc_context(RC_PARAMS):  # type: ignore[arg-type]
        return [_positions(r, name, out), _eps_phi(r, name, out),
                _force_torque(r, name, out), _errors(r, name, out)]


def _positions(r: SimulationResult, name: str, out: Path) -> Path:
    t, axes, m = r.t, r.axes, len(r.axes)
    fig, axs = plt.subplots(m, 1, figsize=(7.2, 1.9 + 1.6 * m), sharex=True, squeeze=False)
    for j, a in enumerate(axes):
        ax = axs[j, 0]
        k, u = _si(np.concatenate([r.x[:, j], r.x_ref[:, j]]), _unit(a, "pos"))
        if r.force_mask[j]:
            # On a force axis the coordinate is the depth behind the surface
            # (task z points into it); its "reference" is the surface itself.
            ax.plot(t, k * r.x[:, j], "-", color="C0", label=f"actual x_{a} (depth)")
            ax.plot(t, k * r.x_ref[:, j], "-.", color="k", lw=1.1,
                    label="reference (on the surface)")
            _shade_no_contact(ax, _no_contact_spans(t, r.f_e[:, j]))
            ax.set_title(f"force axis {a}: tool depth behind the surface", loc="left")
        else:
            ax.plot(t, k * r.x[:, j], "-", color="C0", label=f"actual x_{a}")
            ax.plot(t, k * r.x_ref[:, j], "-.", color="k", lw=1.1, label=f"reference x_d,{a}")
            ax.set_title(f"impedance axis {a}", loc="left")
        ax.set_ylabel(f"x_{a} [{u}]")
        ax.legend(loc="best")
    axs[-1, 0].set_xlabel("time t [s]")
    _finish(fig, axs, f"{name}: reference x_d and actual task coordinates x")
    return save_figure(fig, out / f"{name}_positions.png")


def _running_max(y: np.ndarray, w: int) -> np.ndarray:
    """Max of y over the last w samples (a causal envelope)."""
    from numpy.lib.stride_tricks import sliding_window_view

    if w <= 1 or len(y) < w:
        return y
    pad = np.concatenate([np.full(w - 1, y[0]), y])
    return sliding_window_view(pad, w).max(axis=1)


def _eps_phi(r: SimulationResult, name: str, out: Path) -> Path:
    t, axes = r.t, r.axes
    fig, axs = plt.subplots(3, 1, figsize=(7.2, 6.6), sharex=True,
                            gridspec_kw={"height_ratios": [1, 1, 0.8]})
    compensated = bool(np.any(np.nan_to_num(r.phi)))
    for j, a in enumerate(axes):
        ls = _AXIS_STYLES[j % len(_AXIS_STYLES)]
        axs[0].plot(t, r.eps[:, j], ls=ls, color=f"C{j}", label=f"ε_{a}")
        if compensated:
            axs[1].plot(t, r.phi[:, j], ls=ls, color=f"C{j}", label=f"Φ_{a}")
    units = ", ".join(sorted({_unit(a, "acc") for a in axes}))
    axs[0].set_ylabel(f"ε [{units}]")
    axs[0].set_title("training signal ε (force-impedance error signal)", loc="left")
    axs[1].set_ylabel(f"Φ [{units}]")
    if not compensated:
        axs[1].text(0.5, 0.5, "no compensator: Φ ≡ 0", transform=axs[1].transAxes,
                    ha="center", va="center", fontsize=10, color="0.35")
        axs[1].set_ylim(-1, 1)
        axs[1].set_title("network output Φ", loc="left")
    else:
        axs[1].set_title("network output Φ (compensating acceleration)", loc="left")
    # Envelope of ε: the largest component, held over 10 ms so that zero
    # crossings do not draw spikes down the log axis.
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    w = max(1, int(round(0.01 / dt)))
    env = _running_max(np.nan_to_num(np.max(np.abs(r.eps), axis=1)), w)
    axs[2].semilogy(t, np.maximum(env, 1e-9), color="0.2", lw=1.2,
                    label="max_j |ε_j| over the last 10 ms")
    if np.any(env > 0):
        hi, lo = float(np.max(env)), float(np.min(env[env > 0]))
        axs[2].set_ylim(max(min(lo / 2, hi / 100), hi * 1e-7), hi * 2)
    axs[2].set_ylabel(f"|ε| [{units}]")
    axs[2].set_title("size of ε on a log scale", loc="left")
    axs[2].set_xlabel("time t [s]")
    for ax in axs:
        if ax.lines:
            ax.legend(loc="upper right", ncol=len(axes))
    _finish(fig, axs, f"{name}: training signal ε and network output Φ")
    return save_figure(fig, out / f"{name}_eps_phi.png")


def _force_torque(r: SimulationResult, name: str, out: Path) -> Path:
    t, axes, F = r.t, r.axes, r.force_mask
    fig, axs = plt.subplots(2, 1, figsize=(7.2, 5.2), sharex=True)
    for i, j in enumerate(np.flatnonzero(F)):
        a, u = axes[j], _unit(axes[j], "force")
        axs[0].plot(t, r.f_e[:, j], "-", color=f"C{i}", label=f"contact force f_e,{a}")
        axs[0].plot(t, r.f_d[:, j], "-.", color="k", lw=1.1, label=f"reference f_d,{a}")
        axs[0].set_ylabel(f"force [{u}]")
        _shade_no_contact(axs[0], _no_contact_spans(t, r.f_e[:, j]), label=i == 0)
    axs[0].set_title("reference f_d and contact force f_e (tool on the surface)", loc="left")
    if not F.any():
        axs[0].text(0.5, 0.5, "no force-controlled axis", transform=axs[0].transAxes,
                    ha="center", va="center", color="0.35")
    for i in range(r.tau.shape[1]):
        axs[1].plot(t, r.tau[:, i], ls=_AXIS_STYLES[i % len(_AXIS_STYLES)], color=f"C{i}",
                    label=f"τ_{i + 1} (joint {i + 1})")
    axs[1].set_ylabel("joint torque τ [N·m]")
    axs[1].set_title("joint torques τ", loc="left")
    axs[1].set_xlabel("time t [s]")
    for ax in axs:
        ax.legend(loc="best", ncol=2 if r.tau.shape[1] > 3 else 1)
    _finish(fig, axs, f"{name}: contact force and joint torques")
    return save_figure(fig, out / f"{name}_force_torque.png")


def _errors(r: SimulationResult, name: str, out: Path) -> Path:
    t, axes, F = r.t, r.axes, r.force_mask
    fig, axs = plt.subplots(2, 1, figsize=(7.2, 5.2), sharex=True)
    ef = r.f_e[:, F] - r.f_d[:, F]
    if ef.size:
        k, u = _si(ef, "N")
        for i, j in enumerate(np.flatnonzero(F)):
            axs[0].plot(t, k * (r.f_e[:, j] - r.f_d[:, j]), color=f"C{i}",
                        ls=_AXIS_STYLES[i % len(_AXIS_STYLES)],
                        label=f"e_f,{axes[j]} = f_e − f_d")
        axs[0].set_ylabel(f"force error e_f [{u}]")
        axs[0].axhline(0, color="k", lw=0.6)
        _shade_no_contact(axs[0], _no_contact_spans(t, r.f_e[:, np.flatnonzero(F)[0]]))
    axs[0].set_title("contact force error", loc="left")
    imp = np.flatnonzero(~F)
    if imp.size:
        lin = [j for j in imp if not axes[j].startswith("r")]
        rot = [j for j in imp if axes[j].startswith("r")]
        k, u = _si(r.e[:, lin], "m") if lin else (1.0, "m")
        for i, j in enumerate(imp):
            s, uu = (k, u) if j in lin else _si(r.e[:, rot], "rad")
            axs[1].plot(t, s * r.e[:, j], color=f"C{i}", ls=_AXIS_STYLES[i % len(_AXIS_STYLES)],
                        label=f"e_{axes[j]} = x_d − x [{uu}]")
        units = ([u] if lin else []) + ([_si(r.e[:, rot], "rad")[1]] if rot else [])
        axs[1].set_ylabel(f"coordinate error e [{' | '.join(units)}]")
        axs[1].axhline(0, color="k", lw=0.6)
    axs[1].set_title("coordinate error on the impedance axes", loc="left")
    axs[1].set_xlabel("time t [s]")
    for ax in axs:
        if ax.lines:
            ax.legend(loc="best")
    _finish(fig, axs, f"{name}: contact force error e_f and coordinate error e")
    return save_figure(fig, out / f"{name}_errors.png")


# --- comparisons of the cases -------------------------------------------------------------


def comparison_figures(results: Mapping[str, SimulationResult],
                       outdir: str | os.PathLike) -> list[Path]:
    """Figures that put the cases of a run side by side; returns their paths.

    * ``compare_cases.png`` — one column per case, the same y range on each row:
      force tracking, force error, coordinate error, ε.
    * ``compare_errors_log.png`` — the cases overlaid on log scales: |e_f|,
      coordinate error norm and ‖ε‖∞, where orders of magnitude apart show.

    All cases must share task axes (the same task); the others are skipped
    with a note in the title.
    """
    out = Path(outdir)
    items = list(results.items())
    if not items:
        return []
    axes0 = items[0][1].axes
    same = [(n, r) for n, r in items if r.axes == axes0]
    skipped = [n for n, r in items if r.axes != axes0]
    with plt.rc_context(RC_PARAMS):  # type: ignore[arg-type]
        return [_compare_grid(same, out, skipped), _compare_log(same, out, skipped)]


def write_figures(results: Mapping[str, SimulationResult], metrics: Mapping[str, dict],
                  outdir: str | os.PathLike, compare: Mapping[str, dict] | None = None,
                  jobs: int | None = None) -> None:
    """Every figure of a run folder, drawn in parallel.

    :func:`case_figures` per case, :func:`comparison_figures` (two cases or
    more) and the SSE summary. The figures are independent, so they are drawn by ``jobs`` processes
    (default: one per core; forked, where the platform forks) in about
    1/jobs of the time; each is the same file as when drawn alone.
    """
    from .summary import summary_figure

    out = Path(outdir)
    tasks: list[tuple] = [(fn, r, name, out) for name, r in results.items()
                          for fn in (_positions, _eps_phi, _force_torque, _errors)]
    items = list(results.items())
    if len(items) > 1:
        same = [(n, r) for n, r in items if r.axes == items[0][1].axes]
        skipped = [n for n, r in items if r.axes != items[0][1].axes]
        tasks += [(_compare_grid, same, out, skipped), (_compare_log, same, out, skipped)]
    tasks.append((summary_figure, dict(metrics), out, dict(compare or {})))
    jobs = min(len(tasks), jobs or os.cpu_count() or 1)
    import multiprocessing as mp

    if jobs > 1 and "fork" in mp.get_all_start_methods():
        from concurrent.futures import ProcessPoolExecutor

        # the forked workers find the tasks (the logs) in their copy of this module's
        # memory: only an index is sent to them
        _TASKS[:] = tasks
        try:
            with ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork")) as pool:
                for f in [pool.submit(_draw_task, i) for i in range(len(tasks))]:
                    f.result()  # re-raises a figure's error here
        finally:
            _TASKS.clear()
    else:
        for task in tasks:
            _draw(*task)


_TASKS: list[tuple] = []


def _draw_task(i: int) -> None:
    _draw(*_TASKS[i])


def _draw(fn, *args) -> None:
    with plt.rc_context(RC_PARAMS):  # type: ignore[arg-type]
        fn(*args)


def _compare_grid(items, out: Path, skipped) -> Path:
    r0 = items[0][1]
    F, axes = r0.force_mask, r0.axes
    lin_imp = [j for j in np.flatnonzero(~F) if not axes[j].startswith("r")]
    ncol = len(items)
    fig, axs = plt.subplots(4, ncol, figsize=(3.6 * ncol + 0.6, 8.2), sharex=True,
                            sharey="row", squeeze=False)
    ke, ue = _si(np.concatenate([(r.f_e[:, F] - r.f_d[:, F]).ravel() for _, r in items]), "N")
    kp, up = _si(np.concatenate([r.e[:, lin_imp].ravel() for _, r in items]), "m") \
        if lin_imp else (1.0, "m")
    for c, (name, r) in enumerate(items):
        col = CASE_COLORS[c % len(CASE_COLORS)]
        t = r.t
        for i, j in enumerate(np.flatnonzero(F)):
            ls = _AXIS_STYLES[i % len(_AXIS_STYLES)]
            axs[0, c].plot(t, r.f_e[:, j], ls=ls, color=col, label=f"f_e,{axes[j]}")
            axs[0, c].plot(t, r.f_d[:, j], "-.", color="k", lw=1.0, label=f"f_d,{axes[j]}")
            _shade_no_contact(axs[0, c], _no_contact_spans(t, r.f_e[:, j]), label=i == 0)
            axs[1, c].plot(t, ke * (r.f_e[:, j] - r.f_d[:, j]), ls=ls, color=col,
                           label=f"e_f,{axes[j]}")
        for i, j in enumerate(lin_imp):
            axs[2, c].plot(t, kp * r.e[:, j], ls=_AXIS_STYLES[i % len(_AXIS_STYLES)],
                           color=col, label=f"e_{axes[j]}")
        for k, a in enumerate(axes):
            axs[3, c].plot(t, r.eps[:, k], ls=_AXIS_STYLES[k % len(_AXIS_STYLES)], color=col,
                           lw=1.1, label=f"ε_{a}")
        axs[0, c].set_title(name, fontsize=10, fontweight="bold", color=col)
        axs[-1, c].set_xlabel("time t [s]")
        for ax in axs[:, c]:
            if ax.lines:
                ax.legend(loc="best", fontsize=7)
    axs[0, 0].set_ylabel("force [N]")
    axs[1, 0].set_ylabel(f"force error e_f [{ue}]")
    axs[2, 0].set_ylabel(f"coordinate error e [{up}]")
    axs[3, 0].set_ylabel("ε [m/s²]")
    note = f" (not shown, other task: {', '.join(skipped)})" if skipped else ""
    _finish(fig, axs, f"The cases side by side, same scale on each row{note}")
    return save_figure(fig, out / "compare_cases.png")


def _compare_log(items, out: Path, skipped) -> Path:
    r0 = items[0][1]
    F, axes = r0.force_mask, r0.axes
    lin_imp = [j for j in np.flatnonzero(~F) if not axes[j].startswith("r")]
    fig, axs = plt.subplots(3, 1, figsize=(7.2, 6.8), sharex=True)
    floor = {0: 1e-6, 1: 1e-9, 2: 1e-6}
    for c, (name, r) in enumerate(items):
        col = CASE_COLORS[c % len(CASE_COLORS)]
        t = r.t
        curves = [
            np.max(np.abs(r.f_e[:, F] - r.f_d[:, F]), axis=1) if F.any() else None,
            np.linalg.norm(r.e[:, lin_imp], axis=1) if lin_imp else None,
            np.max(np.abs(r.eps), axis=1),
        ]
        for i, y in enumerate(curves):
            if y is not None:
                axs[i].semilogy(t, np.maximum(y, floor[i]), color=col, lw=1.1, label=name)
    axs[0].set_ylabel("|e_f| [N]")
    axs[0].set_title("contact force error |f_e − f_d|", loc="left")
    axs[1].set_ylabel("‖e‖ [m]")
    axs[1].set_title("coordinate error on the impedance axes ‖x_d − x‖", loc="left")
    axs[2].set_ylabel("‖ε‖∞ [m/s²]")
    axs[2].set_title("training signal ‖ε‖∞ (largest component)", loc="left")
    axs[2].set_xlabel("time t [s]")
    for ax in axs:
        if ax.lines:
            ax.legend(loc="best")
    note = f" (not shown: {', '.join(skipped)})" if skipped else ""
    _finish(fig, axs, f"Errors of the cases on log scales{note}")
    return save_figure(fig, out / "compare_errors_log.png")
