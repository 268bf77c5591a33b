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


def provenance(config_hash: str, seed: int | None = None, *,
               inputs: Mapping[str, str | os.PathLike] | None = None,
               seeds: Mapping[str, int] | None = None) -> dict:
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

    from . import __version__

    out = {
        "config_sha256": config_hash,
        "seed": seed,
    }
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
    atomic_write(path, json.dumps(_json_safe([{"t": e.t, "kind": e.kind, "values": e.values}
                                              for e in events]),
                                  indent=1, allow_nan=False) + "\n")


def write_npz(path: str | os.PathLike, **arrays) -> None:
    """An ``.npz`` archive, written atomically."""
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write(path, buf.getvalue())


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
