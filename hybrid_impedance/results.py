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
