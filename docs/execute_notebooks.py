"""Execute the tutorials (``docs/tutorials/*.py``, jupytext ``py:percent``) into notebooks.

Each plain-text notebook is read with jupytext, executed top to bottom by a fresh
Jupyter kernel (nbclient) with the repository's root as its working directory, and
written with its outputs to ``build/docs/notebooks/<name>.ipynb`` (or ``--out``),
where ``docs/gen_pages.py`` picks it up for the site (mkdocs-jupyter renders it,
``execute: false``). A cell that raises stops the script with exit code 1, naming
the notebook and the cell, so CI fails on a tutorial that no longer runs.

    python docs/execute_notebooks.py               # both tutorials
    python docs/execute_notebooks.py your_arm      # one
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import jupytext
import nbformat
from jupyter_client import KernelManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
DEFAULT_OUT = ROOT / "build" / "docs" / "notebooks"


def execute(src: Path, out_dir: Path, timeout: float) -> float:
    """Execute one tutorial into ``out_dir/<stem>.ipynb``; returns the seconds it took."""
    nb = jupytext.read(src)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hic-kernel-") as sockets:
        # IPC sockets in a private folder, not TCP: the kernel listens on no port
        km = KernelManager(kernel_name="python3", transport="ipc",
                           ip=os.path.join(sockets, "kernel"))
        client = NotebookClient(nb, km=km, timeout=timeout, kernel_name="python3",
                                resources={"metadata": {"path": str(ROOT)}})
        client.execute()
    seconds = time.perf_counter() - t0
    out_dir.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, out_dir / f"{src.stem}.ipynb")
    return seconds


def main(argv: list[str] | None = None) -> int:
    """Execute the tutorials named (default: all); exit code 1 if one fails."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="tutorials by name (default: all)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder of the notebooks")
    parser.add_argument("--timeout", type=float, default=600.0, help="per cell, s")
    args = parser.parse_args(argv)
    sources = sorted((DOCS / "tutorials").glob("*.py"))
    if args.names:
        sources = [s for s in sources if s.stem in args.names]
        if len(sources) != len(args.names):
            parser.error(f"unknown tutorial among {args.names}")
    # The kernel draws inline (matplotlib's default in a kernel) unless told otherwise.
    os.environ.pop("MPLBACKEND", None)
    for src in sources:
        try:
            seconds = execute(src, args.out, args.timeout)
        except CellExecutionError as exc:
            print(f"{src.relative_to(ROOT)}: a cell failed:\n{exc}", file=sys.stderr)
            return 1
        print(f"{src.relative_to(ROOT)}: executed in {seconds:.1f} s -> "
              f"{args.out / (src.stem + '.ipynb')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
