"""``hic-run CONFIG``: run every case of an experiment and write a run folder."""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from .errors import ConfigError, HybridImpedanceError

REPORT = "please report it with your config at the project's issue tracker"


def _table(metrics: dict, compare: dict) -> str:
    cols = [("sse_pos", "SSE(pos)"), ("sse_vel", "SSE(vel)"), ("sse_fe", "SSE(f_e)")]
    head = f"{'case':<14}" + "".join(f"{label:>12}{'paper':>11}" for _, label in cols)
    lines = [head, "-" * len(head)]
    for case, m in metrics.items():
        ref = compare.get(case, {})
        row = f"{case:<14}"
        for key, _ in cols:
            ref_val = ref.get(key)
            row += f"{m[key]:>12.4g}" + (f"{ref_val:>11.4g}" if ref_val is not None
                                          else f"{'-':>11}")
        lines.append(row)
    if len(metrics) == 2:
        (na, a), (nb, b) = metrics.items()
        ratio = "".join(f"{a[k] / b[k] if b[k] else float('inf'):>12.3g}{'':>11}"
                        for k, _ in cols)
        lines.append(f"ratio {na} / {nb}")
        lines.append(f"{'':<14}" + ratio)
    return "\n".join(lines)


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
    from .results import atomic_write, provenance, write_case_csv, write_metrics

    cfg = load_config(args.config)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    if out.exists() and not args.force:
        raise ConfigError("--out", f"run folder {out} exists; pass --force to replace it")
    live = _start_viz(args, cfg)
    # Everything goes to a partial folder first, renamed into place when complete.
    partial = out.with_name(f"{out.name}.partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    atomic_write(partial / "PARTIAL", "this run folder is incomplete (interrupted or failed)\n")

    t0 = time.perf_counter()
    runs = run_experiment(cfg, args.cases,
                          progress=lambda name: print(f"running case {name} ...", flush=True))
    elapsed = time.perf_counter() - t0
    metrics = {name: r.metrics for name, r in runs.items()}
    for name, r in runs.items():
        write_case_csv(partial / f"{name}.csv", r.result)
        for tag, w in (("initial", r.weights_initial), ("final", r.weights_final)):
            if w is not None:
                w.save(partial / f"{name}_weights_{tag}.npz")
        if r.result.events:
            import json

            atomic_write(partial / f"{name}_events.json", json.dumps(
                [{"t": e.t, "kind": e.kind, "values": e.values} for e in r.result.events],
                indent=1) + "\n")
    if args.html:
        from .viz import write_case_html

        write_case_html(runs.values(), partial)
    base_seed = cfg.base.seed
    write_metrics(partial / "metrics.json", metrics,
                  {"config": cfg.name, **provenance(cfg.hash(), base_seed),
                   "compare": cfg.compare})
    atomic_write(partial / "config.resolved.yaml", dump_resolved(cfg))
    if not args.no_figures:
        from .figures import case_figures, comparison_figures, summary_figure

        for name, r in runs.items():
            case_figures(r.result, name, partial / "figures")
        if len(runs) > 1:
            comparison_figures({n: r.result for n, r in runs.items()}, partial / "figures")
        summary_figure(metrics, partial / "figures", cfg.compare)
    (partial / "PARTIAL").unlink()
    if out.exists():
        old = out.with_name(f"{out.name}.old")
        if old.exists():
            shutil.rmtree(old)
        out.rename(old)
        partial.rename(out)
        shutil.rmtree(old)
    else:
        partial.rename(out)

    print(_table(metrics, cfg.compare))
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
