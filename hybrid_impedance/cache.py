"""Where the package keeps what later processes reuse: compiled kernels, checked URDFs."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/hybrid-impedance``, by default ``~/.cache/hybrid-impedance``."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "hybrid-impedance"


def kernel_cache_dir() -> str:
    """Where numba caches the compiled kernels (see :mod:`hybrid_impedance.kernels`).

    ``NUMBA_CACHE_DIR`` when set, else ``cache_root() / "numba-<digest>"``, the
    digest of numba's version and of every source file of the kernels.
    """
    import hashlib
    from importlib.metadata import version

    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    digest = hashlib.sha256(version("numba").encode())
    for f in sorted((Path(__file__).parent / "kernels").glob("*.py")):
        digest.update(f.name.encode() + f.read_bytes())
    return str(cache_root() / f"numba-{digest.hexdigest()[:16]}")
