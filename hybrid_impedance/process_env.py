"""Environment variables set for a block: this process and the processes it starts.

The one save-and-restore of ``os.environ`` that the path switches
(:func:`hybrid_impedance.control.compensators.base.python_reference`,
:func:`hybrid_impedance.control.passivity.python_layers`) and the sweep's local
workers (one BLAS thread each) share: a variable is what a child process
inherits, so a switch set here reaches sweep workers spawned inside the block.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping

__all__ = ["environment"]


@contextlib.contextmanager
def environment(values: Mapping[str, str], *, override: bool = True) -> Iterator[None]:
    """Within the block, ``os.environ`` holds ``values``; afterwards, what it held before.

    Args:
        values: variable name → value.
        override: False keeps a variable the user already set (``setdefault``).
    """
    saved = {k: os.environ.get(k) for k in values}
    for k, v in values.items():
        if override:
            os.environ[k] = v
        else:
            os.environ.setdefault(k, v)
    try:
        yield
    finally:
        for k, old in saved.items():
            if old is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = old
