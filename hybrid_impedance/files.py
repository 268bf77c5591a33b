"""The one way the package writes a file: atomically (docs/design.md "The layers").

A file is written to a temporary name in its folder, flushed to disk and renamed
over its final name, so an interrupted writer never leaves a truncated file under
that name. Every writer uses it: run folders (:mod:`hybrid_impedance.experiment.run_folder`),
the viewer's pages (:mod:`hybrid_impedance.viz.html`), sweeps and the benchmark. It sits
at the bottom (layer 0) because the viz layer, below the experiment's run folders,
writes files too.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write"]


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
