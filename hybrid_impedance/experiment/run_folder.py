"""Writing a run folder: per-case CSV logs, metrics.json, the resolved config.

Every file is written atomically (to a temporary name in the same folder, then
renamed), so an interrupted run never leaves a truncated file under a final
name.
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write
from ..simulation.loop import SimulationResult


def result_columns(r: SimulationResult) -> tuple[list[str], np.ndarray]:
    """Column names and an (N, k) table of a run's log.

    Joint columns are numbered from 1 (``q_1``); task columns carry the axis
    name (``x_z`` is the task coordinate on the task z axis, ``eps_x`` the
    training signal on the task x axis). ``f_e``/``f_d`` are the normal force
    on the wall and its reference (the task z axis, which is the wall's
    inward normal). Every column is the true signal; with non-ideal sensors
    ``q_meas_i``, ``dq_meas_i``, ``x_meas_<ax>``, ``dx_meas_<ax>`` and
    ``f_e_meas_<ax>`` are what the controller was given; with actuators that are
    not ideal ``tau_applied_i`` (last) is the torque they applied.
    """
    n = r.q.shape[1]
    cols: list[tuple[str, np.ndarray]] = [("t", r.t)]
    joint = [("q", r.q), ("dq", r.dq), ("ddq", r.ddq), ("tau", r.tau),
             ("tau_friction", r.tau_friction), ("tau_contact", r.tau_contact)]
    if r.tau_cmd is not None:  # the command before a torque limit saturated it
        joint.append(("tau_cmd", r.tau_cmd))
    for name, arr in joint:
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
    # Non-ideal sensors: what the controller was given, beside the true signals.
    for name in ("q_meas", "dq_meas"):
        meas = getattr(r, name, None)
        if meas is not None:
            cols += [(f"{name}_{i + 1}", meas[:, i]) for i in range(n)]
    for name in ("x_meas", "dx_meas", "f_e_meas"):
        meas = getattr(r, name, None)
        if meas is not None:
            cols += [(f"{name}_{ax}", meas[:, j]) for j, ax in enumerate(r.axes)]
    # Actuators that are not ideal (plant.actuation): the torque they applied (last).
    applied = getattr(r, "tau_applied", None)
    if applied is not None:
        cols += [(f"tau_applied_{i + 1}", applied[:, i]) for i in range(n)]
    names = [c[0] for c in cols]
    return names, np.column_stack([c[1] for c in cols]) if cols else np.zeros((0, 0))


def write_case_csv(path: str | os.PathLike, r: SimulationResult) -> None:
    """One row per control sample, with a header line."""
    import io

    names, table = result_columns(r)
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    atomic_write(path, buf.getvalue())


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes."""
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def provenance(config_hash: str | None, seed: int | None = None, *,
               inputs: Mapping[str, str | os.PathLike] | None = None,
               seeds: Mapping[str, int | None] | None = None) -> dict:
    """Versions and hashes that identify how a result was produced.

    Args:
        config_hash: SHA-256 of the resolved config.
        seed: the config's top-level seed.
        inputs: files the result depends on besides the config (URDFs), by
            name; their SHA-256 is recorded, since the config names them only
            by path.
        seeds: the seed each case's random numbers were drawn from.
    """
    import pinocchio

    from .._version import __version__

    out: dict[str, Any] = {"config_sha256": config_hash, "seed": seed}
    if seeds is not None:
        out["seeds"] = dict(seeds)
    if inputs:
        out["inputs_sha256"] = {name: file_sha256(p) for name, p in inputs.items()}
    out["versions"] = {
        "hybrid_impedance": __version__,
        "pinocchio": pinocchio.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
    return out


def _json_safe(obj):
    """NaN and ±inf as null: metrics.json stays strict JSON after a fault."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def write_metrics(path: str | os.PathLike, cases: Mapping[str, dict], extra: dict) -> None:
    """``metrics.json``: ``{"cases": {name: metrics}, ...extra}`` (strict JSON)."""
    atomic_write(path, json.dumps(_json_safe({"cases": dict(cases), **extra}), indent=2,
                                  sort_keys=False, allow_nan=False) + "\n")


def write_events(path: str | os.PathLike, events) -> None:
    """``<case>_events.json``: the run's events, ``[{"t", "kind", "values"}]``."""
    atomic_write(path, json.dumps(_json_safe([{"t": float(e.t), "kind": e.kind,
                                               "values": e.values} for e in events]),
                                  indent=1, allow_nan=False) + "\n")


def replace_dir(new: str | os.PathLike, target: str | os.PathLike) -> None:
    """Put folder ``new`` at ``target``, replacing a folder there, never leaving neither.

    On Linux the two folders are swapped by one atomic ``renameat2(RENAME_EXCHANGE)``
    and the old one is deleted after; elsewhere (or on file systems without
    it) ``target`` is first renamed to ``<target>.old``, which
    :func:`recover_dir` puts back if the process dies before the second rename.
    """
    import shutil

    new, target = Path(new), Path(target)
    if not target.exists():
        os.rename(new, target)
        return
    if _exchange(new, target):
        # `new` now holds the previous result: mark it before deleting it, so an
        # interruption here leaves nothing that reads as complete.
        (new / "PARTIAL").write_text("previous run folder, being deleted\n")
        shutil.rmtree(new)
        return
    old = target.with_name(f"{target.name}.old")
    if old.exists():
        shutil.rmtree(old)
    os.rename(target, old)
    os.rename(new, target)
    shutil.rmtree(old)


def recover_dir(target: str | os.PathLike) -> bool:
    """Restore ``<target>.old`` to ``target`` if a replacement died between its renames."""
    target = Path(target)
    old = target.with_name(f"{target.name}.old")
    if old.is_dir() and not target.exists():
        os.rename(old, target)
        return True
    return False


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    rc = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return rc == 0


#: Files by which a folder is recognised as a run folder (``--force`` replaces only those).
RUN_FOLDER_FILES = ("metrics.json", "PARTIAL", "config.resolved.yaml")


def is_run_folder(path: str | os.PathLike) -> bool:
    """A folder this toolkit wrote (or an empty one)."""
    path = Path(path)
    return path.is_dir() and (not any(path.iterdir())
                              or any((path / f).exists() for f in RUN_FOLDER_FILES))


def sse_table(metrics: Mapping[str, dict], compare: Mapping[str, dict] | None = None) -> str:
    """The table ``hic-run`` prints.

    SSE per case beside reference values, and the ratio of the first case to the second
    when there are two.
    """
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
    :meth:`write` fills it, removes the marker and swaps it with ``<out>``
    (:func:`replace_dir`), so a failed or interrupted run loses nothing
    already written. ``force`` replaces only a folder this toolkit wrote.

    Raises:
        RunFolderExistsError: ``out`` exists and ``force`` is False.
        RunFolderError: ``out`` is not a run folder, or cannot be created.
    """

    def __init__(self, out: str | os.PathLike, *, force: bool = False):
        import shutil

        from ..errors import RunFolderError, RunFolderExistsError

        self.out = Path(out)
        #: True when an interrupted replacement of ``out`` was undone on creation
        #: (``<out>.old`` moved back); the caller says so.
        self.restored = recover_dir(self.out)
        if self.out.exists():
            if not force:
                raise RunFolderExistsError(self.out, self.restored)
            if not is_run_folder(self.out):
                raise RunFolderError(f"{self.out} exists and is not a hic-run folder (no "
                                     "metrics.json); force replaces only run folders")
        self.partial = self.out.with_name(f"{self.out.name}.partial")
        try:
            if self.partial.exists():
                if not is_run_folder(self.partial):
                    raise RunFolderError(f"{self.partial} exists and is not a partial hic-run "
                                         "folder; move it away")
                shutil.rmtree(self.partial)
            self.partial.mkdir(parents=True)
            atomic_write(self.partial / "PARTIAL",
                         "this run folder is incomplete (interrupted or failed)\n")
        except OSError as exc:
            raise RunFolderError(f"cannot create the run folder {self.partial}: {exc}") from exc

    def write(self, runs: Mapping, *, name: str, spec=None,
              compare: Mapping | None = None,
              extras: Sequence[Callable[[Path], object]] = ()) -> Path:
        """Write every file of the runs and move the folder into place; returns ``out``.

        Files: ``<case>.csv`` (one row per control sample), ``<case>_<suffix>``
        per artifact of its compensator (the network's ``weights_{initial,final}.npz``),
        ``<case>_events.json`` (when
        something happened), ``metrics.json``, ``config.resolved.yaml`` (when
        given), then whatever ``extras`` write (figures, replays).

        Args:
            runs: case name → a case run (``result``, ``metrics``, ``artifacts``:
                file suffix → contents).
            name: experiment name, recorded in metrics.json.
            spec: the :class:`~hybrid_impedance.schema.Experiment` that ran, when
                it has a YAML form: written as ``config.resolved.yaml`` (which
                repeats the run), its hash and seed recorded in metrics.json.
            compare: reference numbers per case, recorded in metrics.json.
            extras: callables ``extra(folder)`` that write more files into the
                partial folder before it is moved into place (the layers above
                draw figures and replays this way: :mod:`hybrid_impedance.viz`
                is not imported here).
        """
        from ..errors import RunFolderError

        try:
            return self._write(runs, name=name, spec=spec, compare=compare, extras=extras)
        except OSError as exc:  # disk full, permissions: one line; the old result stays
            raise RunFolderError(f"cannot write the run folder {self.partial}: {exc}") from exc

    def _write(self, runs: Mapping, *, name, spec, compare, extras) -> Path:
        partial, out = self.partial, self.out
        metrics = {case: r.metrics for case, r in runs.items()}
        for case, r in runs.items():
            write_case_csv(partial / f"{case}.csv", r.result)
            for suffix, data in getattr(r, "artifacts", {}).items():  # the compensator's files
                atomic_write(partial / f"{case}_{suffix}", data)
            if r.result.events:
                write_events(partial / f"{case}_events.json", r.result.events)
        urdfs = {}
        for r in runs.values():
            src = getattr(r.built.robot, "source", None)
            if src is not None and Path(src.path).is_file():
                urdfs[Path(src.path).name] = src.path
        seeds = {case: getattr(r, "seed", None) for case, r in runs.items()}
        write_metrics(partial / "metrics.json", metrics,
                      {"config": name, "completed": all(m.get("completed", True)
                                                        for m in metrics.values()),
                       **provenance(spec.hash() if spec is not None else None,
                                    spec.base.seed if spec is not None else None,
                                    inputs=urdfs, seeds=seeds),
                       "compare": dict(compare or {})})
        if spec is not None:
            from ..schema.config import dump_resolved

            atomic_write(partial / "config.resolved.yaml", dump_resolved(spec))
        for extra in extras:
            extra(partial)
        (partial / "PARTIAL").unlink()
        replace_dir(partial, out)
        return out
