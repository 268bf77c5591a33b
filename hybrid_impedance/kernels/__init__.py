"""Compiled kernels: the one implementation of each equation of the hot path.

Every function here is a numba ``@njit`` kernel with ``cache=True``: it is
compiled the first time a run calls it (never at import) and loaded from the
on-disk cache by later processes (sweep workers included). The cache lives in
``NUMBA_CACHE_DIR`` when that is set, else in
``$XDG_CACHE_HOME/hybrid-impedance/numba-<digest>`` (``~/.cache`` by default),
where the digest covers the source of every kernel module and numba's
version: numba checks only a kernel's own file for changes, and the kernels
call each other across files, so a change anywhere here starts a fresh cache.

The classes of the core (:class:`~hybrid_impedance.robot.model.Friction`,
the walls, :class:`~hybrid_impedance.control.compensators.NeuralCompensator`, the
controller, the Pinocchio plant) call these kernels; there is no second numpy
copy of an equation. ``NUMBA_DISABLE_JIT=1`` runs the same functions as plain
Python (debugging, coverage; the test suite runs one physics test that way).

Pinocchio stays in Python: the kernels take what only Pinocchio computes
(M, h, J, J̇q̇, ``aba``) as arrays, many of them live views into ``pin.Data``.
numba's call overhead is about 0.25 µs per argument, so the work of a control
period is fused into a few kernels with packed arguments.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

from ..cache import kernel_cache_dir

CACHE_DIR = kernel_cache_dir()
numba.config.CACHE_DIR = CACHE_DIR  # type: ignore[attr-defined]

F = TypeVar("F", bound=Callable[..., Any])


def kernel(fn: F) -> F:
    """Compile fn with numba (lazily, cached on disk; numpy's floating-point error model).

    ``error_model="numpy"``: a division by zero gives inf or NaN, as in numpy, which
    the loop's finiteness checks report, instead of raising inside a kernel.
    """
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)  # type: ignore[return-value]
