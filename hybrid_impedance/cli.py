"""``hic-run CONFIG``: run every case of an experiment and write a run folder."""

from __future__ import annotations

import argparse
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

from .errors import HybridImpedanceError, RunFolderError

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

    from .config import load_config

    cfg = load_config(args.config)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    if out.exists() and not args.force:  # before the (slower) checks below
        raise RunFolderError(f"--out: run folder {out} exists; pass --force to replace it")
    # Every case is built (URDF, names, reachability) before anything is written.
    from .experiment import check_experiment

    check_experiment(cfg, args.cases)
    partial = prepare_run_folder(out, args.force)
    try:
        return _run_into(cfg, args, out, partial)
    except KeyboardInterrupt:
        print(f"hic-run: interrupted; {out} is unchanged, the incomplete output is in "
              f"{partial} (marked PARTIAL)", file=sys.stderr)
        return 130
    except OSError as exc:
        raise RunFolderError(f"cannot write the run folder {partial}: {exc}") from exc


RUN_FOLDER_FILES = ("metrics.json", "PARTIAL", "config.resolved.yaml")


def _is_run_folder(path: Path) -> bool:
    return path.is_dir() and (not any(path.iterdir())
                              or any((path / f).exists() for f in RUN_FOLDER_FILES))


def prepare_run_folder(out: Path, force: bool) -> Path:
    """Check ``out`` may be written, and create ``<out>.partial`` marked PARTIAL.

    Everything is written to the partial folder, which replaces ``out`` only
    when complete (:func:`~hybrid_impedance.results.replace_dir`), so an
    interrupted run never touches a previous result.

    Raises:
        RunFolderError: ``out`` exists and ``force`` is not set, or it is not a
            run folder (``--force`` never deletes anything else), or it
            cannot be created.
    """
    from .results import atomic_write, recover_dir

    if recover_dir(out):
        print(f"hic-run: restored {out} from {out.name}.old (a replacement was interrupted)",
              file=sys.stderr)
    if out.exists():
        if not force:
            raise RunFolderError(f"--out: run folder {out} exists; pass --force to replace it")
        if not _is_run_folder(out):
            raise RunFolderError(f"--out: {out} exists and is not a hic-run folder (no "
                                 "metrics.json); --force replaces only run folders")
    partial = out.with_name(f"{out.name}.partial")
    try:
        if partial.exists():
            if not _is_run_folder(partial):
                raise RunFolderError(f"{partial} exists and is not a partial hic-run folder; "
                                     "move it away")
            shutil.rmtree(partial)
        partial.mkdir(parents=True)
        atomic_write(partial / "PARTIAL",
                     "this run folder is incomplete (interrupted or failed)\n")
    except OSError as exc:
        raise RunFolderError(f"--out: cannot create {partial}: {exc}") from exc
    return partial


def _run_into(cfg, args, out: Path, partial: Path) -> int:
    from .config import dump_resolved
    from .experiment import run_experiment
    from .results import (
        atomic_write,
        provenance,
        replace_dir,
        write_case_csv,
        write_events,
        write_metrics,
        write_npz,
    )

    t0 = time.perf_counter()
    runs = run_experiment(cfg, args.cases,
                          progress=lambda name: print(f"running case {name} ...", flush=True))
    elapsed = time.perf_counter() - t0
    metrics = {name: r.metrics for name, r in runs.items()}
    for name, r in runs.items():
        write_case_csv(partial / f"{name}.csv", r.result)
        for tag, w in (("initial", r.weights_initial), ("final", r.weights_final)):
            if w is not None:
                write_npz(partial / f"{name}_weights_{tag}.npz", W1=w.W1, B1=w.B1, W2=w.W2,
                          B2=w.B2)
        if r.result.events:
            write_events(partial / f"{name}_events.json", r.result.events)
    urdfs = {Path(r.config.robot.urdf).name: r.config.robot.urdf for r in runs.values()}
    seeds = {name: r.seed for name, r in runs.items()}
    write_metrics(partial / "metrics.json", metrics,
                  {"config": cfg.name,
                   **provenance(cfg.hash(), cfg.base.seed, inputs=urdfs, seeds=seeds),
                   "compare": cfg.compare})
    atomic_write(partial / "config.resolved.yaml", dump_resolved(cfg))
    if not args.no_figures:
        from .figures import case_figures, summary_figure

        for name, r in runs.items():
            case_figures(r.result, name, partial / "figures")
        summary_figure(metrics, partial / "figures", cfg.compare)
    (partial / "PARTIAL").unlink()
    replace_dir(partial, out)

    print(_table(metrics, cfg.compare))
    print(f"\n{len(runs)} case(s) in {elapsed:.1f} s; results in {out}/")
    faults = [(name, r.result.fault) for name, r in runs.items() if r.result.fault is not None]
    if faults:
        name, fault = faults[0]
        more = f" (and {len(faults) - 1} more faulted case(s))" if len(faults) > 1 else ""
        print(f"hic-run: error: case {name} stopped at {fault}{more}; the samples before it "
              f"and {name}_events.json are in {out}/", file=sys.stderr)
        return fault.exit_code
    return 0


def _save_traceback() -> str:
    """Write the current exception's traceback to a file; '' if that fails."""
    import tempfile
    import traceback

    try:
        fd, path = tempfile.mkstemp(prefix="hic-run-traceback-", suffix=".txt")
        with open(fd, "w") as f:
            f.write(f"hic-run {' '.join(sys.argv[1:])}\n\n{traceback.format_exc()}")
    except OSError:
        return ""
    return f" (attach the traceback in {path})"


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    # A polite kill (SIGTERM, as sent by a batch scheduler) stops like Ctrl-C.
    previous = None
    if threading.current_thread() is threading.main_thread() \
            and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        previous = signal.signal(signal.SIGTERM, _sigterm)
    try:
        code = run(argv)
    except HybridImpedanceError as exc:
        print(f"hic-run: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except KeyboardInterrupt:
        print("hic-run: interrupted; no run folder was changed", file=sys.stderr)
        code = 130
    except Exception as exc:  # an internal bug, not the user's mistake
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())  # one line
        print(f"hic-run: internal error: {msg}; {REPORT}{_save_traceback()}", file=sys.stderr)
        code = 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return code


if __name__ == "__main__":
    sys.exit(main())
