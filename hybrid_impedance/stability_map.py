"""Deprecated: moved to :mod:`hybrid_impedance.studies.stability_map` (removed in the next release).

``python -m hybrid_impedance.stability_map`` still runs it, with the warning.
"""

import sys
import warnings

from .studies.stability_map import MAX_GROWTH, b_critical, classify, main

__all__ = ["MAX_GROWTH", "b_critical", "classify", "main"]

_MOVED = ("hybrid_impedance.stability_map is deprecated; use "
          "hybrid_impedance.studies.stability_map")

if __name__ == "__main__":
    warnings.warn(_MOVED, DeprecationWarning, stacklevel=1)
    sys.exit(main())
warnings.warn(_MOVED, DeprecationWarning, stacklevel=2)
