"""``python -m hybrid_impedance.cli.stability_map RUN_DIR [--out FIG.png]``: the stability map.

Prints the Markdown table of a stability sweep's measured points against the
predicted margin and draws the map (:mod:`hybrid_impedance.studies.stability_map`;
docs/stability.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..studies.stability_map import draw_map, map_records, map_table, read_map_folder

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Print the table and draw the map of a stability sweep's folder; the exit code."""
    ap = argparse.ArgumentParser(prog="python -m hybrid_impedance.cli.stability_map",
                                 description="A stability sweep's measured points against "
                                             "the predicted boundary.")
    ap.add_argument("folder", type=Path, help="the sweep's run folder")
    ap.add_argument("--out", type=Path, default=None,
                    help="figure (default: FOLDER/stability_map.png)")
    args = ap.parse_args(argv)
    sweep, rows, axes = read_map_folder(args.folder)
    recs = map_records(rows, axes)
    print("\n".join(map_table(recs, sweep.cases)))
    out = args.out or args.folder / "stability_map.png"
    draw_map(recs, axes, sweep.cases, out)
    print(f"figure: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
