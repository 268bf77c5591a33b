"""``hic-run CONFIG``: run every case of an experiment and write a run folder."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import ConfigError, HybridImpedanceError

REPORT = "please report it with your config at the project's issue tracker"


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
    args = parser.parse_args(argv)

    from .config import dump_resolved, load_config
    from .experiment import run_experiment
    from .results import RunFolder, sse_table

    cfg = load_config(args.config)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    if out.exists() and not args.force:
        raise ConfigError("--out", f"run folder {out} exists; pass --force to replace it")
    # Everything goes to a partial folder first, renamed into place when complete.
    folder = RunFolder(out, force=True)

    t0 = time.perf_counter()
    runs = run_experiment(cfg, args.cases,
                          progress=lambda name: print(f"running case {name} ...", flush=True))
    elapsed = time.perf_counter() - t0
    metrics = {name: r.metrics for name, r in runs.items()}
    folder.write(runs, name=cfg.name, config_yaml=dump_resolved(cfg),
                 config_sha256=cfg.hash(), seed=cfg.base.seed, compare=cfg.compare,
                 figures=not args.no_figures)

    print(sse_table(metrics, cfg.compare))
    print(f"\n{len(runs)} case(s) in {elapsed:.1f} s; results in {out}/")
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
