"""A griffe extension: the package's Sphinx roles as Markdown code in the API reference.

The docstrings are Google style with Sphinx cross-reference roles (``:class:`~a.B```,
``:meth:`update```, ``:mod:`.kernels```), which ruff and Sphinx read but mkdocstrings
would print as they are. Each role becomes its target as code (the last name only
for a ``~`` target, as Sphinx shows it), and ````x```` becomes `x`; the source files
are not changed.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?[a-z]+:`(~?)([^`]+)`")


def plain(text: str) -> str:
    """A docstring with its roles and reST literals as Markdown code spans."""
    text = _ROLE.sub(lambda m: "`" + (m.group(2).rsplit(".", 1)[-1] if m.group(1)
                                      else m.group(2)) + "`", text)
    return re.sub(r"``([^`]+)``", r"`\1`", text)


class SphinxRoles(griffe.Extension):
    """Rewrites every docstring as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        """Rewrite the docstring of each object griffe loads."""
        if obj.docstring is not None:
            obj.docstring.value = plain(obj.docstring.value)
