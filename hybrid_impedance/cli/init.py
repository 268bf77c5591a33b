"""``hic-init URDF --tool FRAME --surface wall|table [--lock J ...] [--plant franka] --out F``.

Writes a starter config for an arm (:func:`hybrid_impedance.experiment.starter.starter_config`)
and prints what it chose and why; ``--describe`` prints the inspection alone,
and without ``--tool`` the links that could be the tool frame.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError
from .guard import add_version, guarded_main


def run(argv: list[str] | None = None) -> int:
    """Parse the arguments, write the starter config (or describe the arm); the exit code."""
    parser = argparse.ArgumentParser(
        prog="hic-init", description="Inspect an arm and write a starter hic-run config for it.")
    parser.add_argument("urdf", help="URDF file, or a path inside example-robot-data's robots "
                                     "folder (e.g. ur_description/urdf/ur5_robot.urdf)")
    parser.add_argument("--tool", metavar="FRAME",
                        help="the tool frame (--describe without it lists the candidates)")
    parser.add_argument("--surface", choices=("wall", "table"),
                        help="a vertical wall ahead of the arm or a table below the tool")
    parser.add_argument("--lock", nargs="+", default=[], metavar="JOINT",
                        help="joints held fixed (grippers, fingers)")
    parser.add_argument("--out", metavar="FILE.yaml", help="where to write the config")
    parser.add_argument("--force", action="store_true", help="replace an existing --out file")
    parser.add_argument("--describe", action="store_true",
                        help="print the arm's inspection only (joints, limits, masses, tool "
                             "pose and axes, reach)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the posture search")
    parser.add_argument("--plant", choices=("own", "franka"), default="own",
                        help="own (the simulated plants, default) or franka: a Franka FR3 "
                             "through libfranka (franky-sim or a real arm), its plant section "
                             "and a start posture near the robot's home")
    parser.add_argument("--duration", type=float, default=3.0, metavar="S",
                        help="simulated time, s (the slide and the force ramp take all of it)")
    add_version(parser)
    args = parser.parse_args(argv)

    from ..experiment.starter import inspect_arm, starter_config, tool_candidates
    from ..files import atomic_write

    if args.describe and args.tool is None:
        print(tool_candidates(args.urdf, lock=args.lock).describe())
        return 0
    if args.tool is None:
        raise ConfigError("--tool", "the tool frame is needed to write a config; "
                          "'hic-init URDF --describe' lists the frames that could be the tool")
    if args.describe:
        print(inspect_arm(args.urdf, args.tool, lock=args.lock)[1].describe())
        return 0
    if args.surface is None or args.out is None:
        raise ConfigError("--surface/--out", "both are needed to write a config (or pass "
                          "--describe)")
    out = Path(args.out)
    if out.exists() and not args.force:
        raise ConfigError("--out", f"{out} exists; pass --force to replace it")
    if not args.duration > 0:
        raise ConfigError("--duration", f"must be positive, got {args.duration} s")
    sc = starter_config(args.urdf, args.tool, args.surface, lock=args.lock, seed=args.seed,
                        duration=args.duration, plant=args.plant)
    atomic_write(out, sc.yaml())  # a complete file or none
    for line in sc.notes:
        print(line)
    print(f"wrote {out}; run it with: hic-run {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """The ``hic-init`` console script."""
    return guarded_main("hic-init", run, argv, "interrupted; nothing was written")


if __name__ == "__main__":
    sys.exit(main())
