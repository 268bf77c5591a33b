"""Deprecated: moved to :mod:`hybrid_impedance.studies.stability` (removed in the next release)."""

import warnings

from .studies.stability import case_axes, case_stability

__all__ = ["case_axes", "case_stability"]

warnings.warn("hybrid_impedance.stability_config is deprecated; use "
              "hybrid_impedance.studies.stability", DeprecationWarning, stacklevel=2)
