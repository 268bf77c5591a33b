"""Where the package keeps what later processes reuse: compiled kernels, checked URDFs."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/hybrid-impedance``, by default ``~/.cache/hybrid-impedance``."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "hybrid-impedance"
