"""``hic-run CONFIG``: run every case of an experiment and write a run folder.

CONFIG is a YAML file or the name of a shipped config (``hic-run paper``;
``hic-run --list`` shows them).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import ConfigError
from .guard import add_shipped_argument, add_version, guarded_main, listed


def _add_viz_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--viz", action="store_true",
                        help="play the cases in a meshcat live view (prints its URL)")
    parser.add_argument("--speed", type=float, metavar="X",
                        help="live view playback speed (default 1 = real time)")
    parser.add_argument("--viz-port", type=int, metavar="PORT",
                        help="live view web port (default: first free from 7000)")
    parser.add_argument("--viz-host", metavar="ADDR",
                        help="serve the live view on this interface address (default: "
                             "loopback only; another address makes it reachable from "
                             "the network, and a warning says so)")
    parser.add_argument("--html", action="store_true",
                        help="write <case>.html, a standalone replay, per case")


def _start_viz(args, cfg):
    """Check the visualization options and the arms' meshes before running.

    Starts the live view, if asked, so that its URL is printed early.
    """
    if not args.viz and (args.speed is not None or args.viz_port is not None
                         or args.viz_host is not None):
        raise ConfigError("--speed/--viz-port/--viz-host", "only apply with --viz")
    if args.speed is not None and not args.speed > 0:
        raise ConfigError("--speed", f"must be positive, got {args.speed}")
    if not (args.viz or args.html):
        return None
    from ..viz import check_visuals, start_live_view

    check_visuals(cfg, args.cases)
    if not args.viz:
        return None
    return start_live_view(args.viz_port, args.viz_host or "127.0.0.1")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hic-run", description="Run a hybrid impedance control experiment from a YAML config.")
    add_shipped_argument(parser, "config", "config", "experiment config: a YAML file, or the "
                         "name of a shipped config (see --list)")
    parser.add_argument("--out", help="run folder (default: runs/<config name>)")
    parser.add_argument("--case", action="append", dest="cases",
                        help="run only this case (repeatable)")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing run folder")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    _add_viz_arguments(parser)
    add_version(parser)
    return parser


def _fault_exit(runs: dict, out: Path) -> int:
    """Say which case faulted first (the samples are kept); the exit code, 0 without one."""
    faults = [(name, r.result.fault) for name, r in runs.items() if r.result.fault is not None]
    if not faults:
        return 0
    name, fault = faults[0]
    more = f" (and {len(faults) - 1} more faulted case(s))" if len(faults) > 1 else ""
    print(f"hic-run: error: case {name} stopped at {fault}{more}; the samples before it "
          f"and {name}_events.json are in {out}/", file=sys.stderr)
    return fault.exit_code


def _robot_log() -> None:
    """A real arm's plant says on stderr what it does (connecting, moving, the run's start)."""
    import logging

    log = logging.getLogger("hybrid_impedance.plants")
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
        log.propagate = False


def _write_case(partial: Path, name: str, run) -> None:
    """One finished case's logs into the partial folder, before the next case starts.

    A robot's run can end in a way no handler sees (SIGKILL, a power cut): what
    finished is on disk. The folder's complete write at the end rewrites them.
    """
    import io

    import numpy as np

    from ..experiment.run_folder import write_case_csv, write_events
    from ..files import atomic_write

    write_case_csv(partial / f"{name}.csv", run.result)
    if run.result.events:
        write_events(partial / f"{name}_events.json", run.result.events)
    if run.plant_record is not None:
        buf = io.BytesIO()
        np.savez(buf, **run.plant_record)
        atomic_write(partial / f"{name}_plant.npz", buf.getvalue())


def _build(cfg, cases: list[str] | None) -> dict:
    """Every case of the run, built before anything runs or is written.

    Building checks the URDF, names, reachability and weights, so a mistake in the
    last case is reported at once; a robot's kernels are warmed up on our own plant,
    not with the arm waiting.
    """
    from .. import experiment

    built = experiment.prepare_experiment(cfg, cases)
    if any(getattr(sc.plant, "real_robot", False) for sc in built.values()):
        _robot_log()
        from ..experiment.franka import warm_up

        for name in built:
            warm_up(cfg.cases[name])
    return built


def _summary(runs: dict, metrics: dict, compare, elapsed: float, out: Path) -> None:
    """Print the warnings the runs recorded as events, the SSE table and the timing."""
    from ..experiment.run_folder import sse_table

    for name, r in runs.items():
        for ev in r.result.events:
            if ev.kind == "surface_faces_away":
                print(f"hic-run: warning: case {name}: {ev.values['message']}", file=sys.stderr)
    print(sse_table(metrics, compare))
    print(f"\n{len(runs)} case(s) in {elapsed:.1f} s; results in {out}/")


def run(argv: list[str] | None = None) -> int:
    """``hic-run``'s work, given its arguments; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)

    if listed(parser, args, "config", "config"):
        return 0

    from .. import experiment
    from ..experiment.run_folder import RunFolder
    from ..schema.config import load_config, resolve_config

    cfg = load_config(resolve_config(args.config))
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    if out.exists() and not args.force:  # before the (slower) checks below
        raise ConfigError("--out", f"run folder {out} exists; pass --force to replace it")
    built = _build(cfg, args.cases)
    live = _start_viz(args, cfg)
    # Everything goes to a partial folder first, swapped into place when complete.
    folder = RunFolder(out, force=args.force)
    if folder.restored:
        print(f"hic-run: restored {out} from {out.name}.old (a replacement was interrupted)",
              file=sys.stderr)

    t0 = time.perf_counter()
    try:
        runs = experiment.run_experiment(
            cfg, args.cases, built=built,
            progress=lambda name: print(f"running case {name} ...", flush=True),
            done=lambda name, r: _write_case(folder.partial, name, r))
        elapsed = time.perf_counter() - t0
        metrics = {name: r.metrics for name, r in runs.items()}
        # a signal stopped a case: the folder without figures, so that the exit is prompt
        stopped = any(r.result.fault is not None and r.result.fault.kind == "interrupted"
                      for r in runs.values())
        folder.write(runs, name=cfg.name, spec=cfg, compare=cfg.compare,
                     extras=experiment.output_writers(runs, compare=cfg.compare,
                                                      figures=not (args.no_figures
                                                                   or stopped),
                                                      html=args.html and not stopped))
    except KeyboardInterrupt:
        print(f"hic-run: interrupted; {out} is unchanged, the incomplete output is in "
              f"{folder.partial} (marked PARTIAL)", file=sys.stderr)
        return 130

    _summary(runs, metrics, cfg.compare, elapsed, out)
    if live is not None:
        from ..viz import play_cases

        play_cases(live, runs.values(), args.speed or 1.0)
    return _fault_exit(runs, out)


def main(argv: list[str] | None = None) -> int:
    """``hic-run``: exit code 0, 2 (bad input), 3 (a fault), 130 (interrupted) or 1."""
    return guarded_main("hic-run", run, argv, "interrupted; no run folder was changed")


if __name__ == "__main__":
    sys.exit(main())
