"""``hic-run CONFIG``: run every case of an experiment and write a run folder."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import ConfigError, HybridImpedanceError

REPORT = "please report it with your config at the project's issue tracker"


def _add_viz_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--viz", action="store_true",
                        help="play the cases in a meshcat live view (prints its URL)")
    parser.add_argument("--speed", type=float, metavar="X",
                        help="live view playback speed (default 1 = real time)")
    parser.add_argument("--viz-port", type=int, metavar="PORT",
                        help="live view web port (default: first free from 7000)")
    parser.add_argument("--html", action="store_true",
                        help="write <case>.html, a standalone replay, per case")


def _start_viz(args, cfg):
    """Check the visualization options and the arms' meshes before running;
    start the live view (so its URL is printed early) if asked."""
    if not args.viz and (args.speed is not None or args.viz_port is not None):
        raise ConfigError("--speed/--viz-port", "only apply with --viz")
    if args.speed is not None and not args.speed > 0:
        raise ConfigError("--speed", f"must be positive, got {args.speed}")
    if not (args.viz or args.html):
        return None
    from .viz import check_visuals, start_live_view

    check_visuals(cfg, args.cases)
    return start_live_view(args.viz_port) if args.viz else None


def run(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="hic-run", description="Run a hybrid impedance control experiment from a YAML config.")
    parser.add_argument("config", help="experiment config (YAML)")
    parser.add_argument("--out", help="run folder (default: runs/<config name>)")
    parser.add_argument("--case", action="append", dest="cases",
                        help="run only this case (repeatable)")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing run folder")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    _add_viz_arguments(parser)
    args = parser.parse_args(argv)

    from .config import dump_resolved, load_config
    from .experiment import run_experiment
    from .results import RunFolder, sse_table

    cfg = load_config(args.config)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    if out.exists() and not args.force:
        raise ConfigError("--out", f"run folder {out} exists; pass --force to replace it")
    live = _start_viz(args, cfg)
    # Everything goes to a partial folder first, renamed into place when complete.
    folder = RunFolder(out, force=True)

    t0 = time.perf_counter()
    runs = run_experiment(cfg, args.cases,
                          progress=lambda name: print(f"running case {name} ...", flush=True))
    elapsed = time.perf_counter() - t0
    metrics = {name: r.metrics for name, r in runs.items()}
    folder.write(runs, name=cfg.name, config_yaml=dump_resolved(cfg),
                 config_sha256=cfg.hash(), seed=cfg.base.seed, compare=cfg.compare,
                 figures=not args.no_figures, html=args.html)

    print(sse_table(metrics, cfg.compare))
    print(f"\n{len(runs)} case(s) in {elapsed:.1f} s; results in {out}/")
    if live is not None:
        from .viz import play_cases

        play_cases(live, runs.values(), args.speed or 1.0)
    faults = [r.result.fault for r in runs.values() if r.result.fault is not None]
    if faults:
        print(f"hic-run: error: {faults[0]}", file=sys.stderr)
        return faults[0].exit_code
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        code = run(argv)
    except HybridImpedanceError as exc:
        print(f"hic-run: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except KeyboardInterrupt:
        print("hic-run: interrupted; partial results are marked PARTIAL", file=sys.stderr)
        code = 130
    except Exception as exc:  # an internal bug, not the user's mistake
        print(f"hic-run: internal error: {type(exc).__name__}: {exc}; {REPORT}",
              file=sys.stderr)
        code = 1
    return code


if __name__ == "__main__":
    sys.exit(main())
