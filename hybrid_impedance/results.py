"""Writing a run folder: per-case CSV logs, metrics.json, the resolved config.

Every file is written atomically (to a temporary name in the same folder, then
renamed), so an interrupted run never leaves a truncated file under a final
name.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .simulation import SimulationResult


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, data: str | bytes) -> None:
    """Write data to path via a temporary file and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def result_columns(r: SimulationResult, joint_names: list[str] | None = None
                   ) -> tuple[list[str], np.ndarray]:
    """Column names and an (N, k) table of a run's log.

    Joint columns are numbered from 1 (``q_1``); task columns carry the axis
    name (``x_z`` is the task coordinate on the task z axis, ``eps_x`` the
    training signal on the task x axis). ``f_e``/``f_d`` are the normal force
    on the wall and its reference (the task z axis, which is the wall's
    inward normal).
    """
    n = r.q.shape[1]
    cols: list[tuple[str, np.ndarray]] = [("t", r.t)]
    for name, arr in (("q", r.q), ("dq", r.dq), ("ddq", r.ddq), ("tau", r.tau),
                      ("tau_friction", r.tau_friction), ("tau_contact", r.tau_contact)):
        cols += [(f"{name}_{i + 1}", arr[:, i]) for i in range(n)]
    for i, ax in enumerate("xyz"):
        cols.append((f"p_world_{ax}", r.p_world[:, i]))
    for i, ax in enumerate("xyz"):
        cols.append((f"p_ref_{ax}", r.p_ref[:, i]))
    for name, arr in (("x", r.x), ("x_ref", r.x_ref), ("dx", r.dx), ("dx_ref", r.dx_ref),
                      ("e", r.e), ("xdd_t", r.xdd_t), ("x_t", r.x_t), ("phi", r.phi),
                      ("eps", r.eps), ("f_e", r.f_e), ("f_d", r.f_d)):
        cols += [(f"{name}_{ax}", arr[:, j]) for j, ax in enumerate(r.axes)]
    cols.append(("f_e", r.f_contact))
    z = r.axes.index("z") if "z" in r.axes else None
    cols.append(("f_d", r.f_d[:, z] if z is not None and r.force_mask[z]
                 else np.zeros(len(r))))
    cols += [("penetration", r.penetration), ("sigma_min", r.sigma_min),
             ("damping", r.damping)]
    cols += [(f"env_state_{i + 1}", r.env_state[:, i]) for i in range(r.env_state.shape[1])]
    names = [c[0] for c in cols]
    return names, np.column_stack([c[1] for c in cols]) if cols else np.zeros((0, 0))


def write_case_csv(path: str | os.PathLike, r: SimulationResult) -> None:
    """One row per control sample, with a header line."""
    import io

    names, table = result_columns(r)
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    atomic_write(path, buf.getvalue())


def provenance(config_hash: str, seed: int | None = None) -> dict:
    """Versions and hashes that identify how a result was produced."""
    import pinocchio

    from . import __version__

    return {
        "config_sha256": config_hash,
        "seed": seed,
        "versions": {
            "hybrid_impedance": __version__,
            "pinocchio": pinocchio.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
    }


def write_metrics(path: str | os.PathLike, cases: Mapping[str, dict], extra: dict) -> None:
    """``metrics.json``: ``{"cases": {name: metrics}, ...extra}``."""
    atomic_write(path, json.dumps({"cases": dict(cases), **extra}, indent=2, sort_keys=False)
                 + "\n")


def sse_table(metrics: Mapping[str, dict], compare: Mapping[str, dict] | None = None) -> str:
    """The table ``hic-run`` prints: SSE per case beside reference values, and the ratio
    of the first case to the second when there are two."""
    compare = compare or {}
    cols = [("sse_pos", "SSE(pos)"), ("sse_vel", "SSE(vel)"), ("sse_fe", "SSE(f_e)")]
    if any("sse_rot" in m for m in metrics.values()):
        cols.append(("sse_rot", "SSE(rot)"))
    ref_w = 11 if compare else 0  # the reference column only when there are references
    head = f"{'case':<14}" + "".join(f"{label:>12}{'paper':>{ref_w}}" if compare
                                     else f"{label:>12}" for _, label in cols)
    lines = [head, "-" * len(head)]
    for case, m in metrics.items():
        ref = compare.get(case, {})
        row = f"{case:<14}"
        for key, _ in cols:
            ref_val = ref.get(key)
            row += f"{m.get(key, float('nan')):>12.4g}"
            if compare:
                row += f"{ref_val:>11.4g}" if ref_val is not None else f"{'-':>11}"
        lines.append(row)
    if len(metrics) == 2:
        (na, a), (nb, b) = metrics.items()
        ratio = "".join(f"{_ratio(a.get(k), b.get(k)):>12.3g}{'':>{ref_w}}" for k, _ in cols)
        lines.append(f"ratio {na} / {nb}")
        lines.append(f"{'':<14}" + ratio)
    return "\n".join(lines)


def _ratio(a, b) -> float:
    if a is None or b is None:
        return float("nan")
    return a / b if b else float("inf")


class RunFolder:
    """A run folder written so that an interrupted run never looks complete.

    On creation, ``<out>.partial/`` is made and marked with a ``PARTIAL`` file;
    :meth:`write` fills it and renames it to ``<out>`` (replacing an older
    folder only then, so a failed run loses nothing already written).

    Raises:
        RunFolderExistsError: ``out`` exists and ``force`` is False.
    """

    def __init__(self, out: str | os.PathLike, *, force: bool = False):
        import shutil

        from .errors import RunFolderExistsError

        self.out = Path(out)
        if self.out.exists() and not force:
            raise RunFolderExistsError(self.out)
        self.partial = self.out.with_name(f"{self.out.name}.partial")
        if self.partial.exists():
            shutil.rmtree(self.partial)
        self.partial.mkdir(parents=True)
        atomic_write(self.partial / "PARTIAL",
                     "this run folder is incomplete (interrupted or failed)\n")

    def write(self, runs: Mapping, *, name: str, config_yaml: str | None = None,
              config_sha256: str | None = None, seed: int | None = None,
              compare: Mapping | None = None, figures: bool = True,
              html: bool = False) -> Path:
        """Write every file of the runs and move the folder into place; returns ``out``.

        Files: ``<case>.csv`` (one row per control sample), ``<case>_weights_
        {initial,final}.npz`` (network cases), ``<case>_events.json`` (when
        something happened), ``metrics.json``, ``config.resolved.yaml`` (when
        given) and ``figures/``.

        Args:
            runs: case name → a case run (``result``, ``metrics``,
                ``weights_initial``, ``weights_final``).
            name: experiment name, recorded in metrics.json.
            config_yaml: the resolved config that repeats the run.
            config_sha256, seed: provenance recorded in metrics.json.
            compare: reference numbers per case, recorded and drawn.
            figures: write the PNG figures.
            html: write ``<case>.html``, a standalone replay per case (meshcat).
        """
        import shutil

        partial, out = self.partial, self.out
        metrics = {case: r.metrics for case, r in runs.items()}
        for case, r in runs.items():
            write_case_csv(partial / f"{case}.csv", r.result)
            for tag, w in (("initial", r.weights_initial), ("final", r.weights_final)):
                if w is not None:
                    w.save(partial / f"{case}_weights_{tag}.npz")
            if r.result.events:
                atomic_write(partial / f"{case}_events.json", json.dumps(
                    [{"t": float(e.t), "kind": e.kind, "values": e.values}
                     for e in r.result.events], indent=1) + "\n")
        write_metrics(partial / "metrics.json", metrics,
                      {"config": name, **provenance(config_sha256, seed),
                       "compare": dict(compare or {})})
        if config_yaml is not None:
            atomic_write(partial / "config.resolved.yaml", config_yaml)
        if html:
            from .viz import write_case_html

            write_case_html(runs.values(), partial)
        if figures:
            from .figures import case_figures, comparison_figures, summary_figure

            for case, r in runs.items():
                case_figures(r.result, case, partial / "figures")
            if len(runs) > 1:
                comparison_figures({c: r.result for c, r in runs.items()}, partial / "figures")
            summary_figure(metrics, partial / "figures", compare or {})
        (partial / "PARTIAL").unlink()
        if out.exists():
            old = out.with_name(f"{out.name}.old")
            if old.exists():
                shutil.rmtree(old)
            out.rename(old)
            partial.rename(out)
            shutil.rmtree(old)
        else:
            partial.rename(out)
        return out


def write_run_folder(out: str | os.PathLike, runs: Mapping, *, name: str,
                     config_yaml: str | None = None, config_sha256: str | None = None,
                     seed: int | None = None, compare: Mapping | None = None,
                     figures: bool = True, html: bool = False,
                     force: bool = False) -> Path:
    """Write a run folder exactly as ``hic-run`` does (see :meth:`RunFolder.write`).

    Raises:
        RunFolderExistsError: ``out`` exists and ``force`` is False.
    """
    return RunFolder(out, force=force).write(
        runs, name=name, config_yaml=config_yaml, config_sha256=config_sha256, seed=seed,
        compare=compare, figures=figures, html=html)
