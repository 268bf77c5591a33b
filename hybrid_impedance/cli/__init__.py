"""The command lines: ``hic-run`` (:mod:`.run`) and ``hic-sweep`` (:mod:`.sweep`).

They parse flags and call the library; :mod:`.guard` turns what they raise
into one stderr line and an exit code.
"""

from .run import main

__all__ = ["main"]
