"""Running a sweep's points: the worker (one point, every case), local processes or Dask."""

from __future__ import annotations

import contextlib
import hashlib
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ...errors import ConfigError
from ...process_env import environment
from ...schema.config import parse_config
from ...schema.sweep import builtin_range
from .points import Sweep

if TYPE_CHECKING:
    from ...experiment.run import CaseRun

# ---------------------------------------------------------------------------
# Running a point (in a worker process)


def error_fields(exc: BaseException) -> dict:
    """A failed row's status, error_type and error (one line) for an exception."""
    # One line for the table: a multi-line message (Dask's, for one) is joined, not cut.
    msg = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    if len(msg) > 500:
        msg = msg[:497] + "..."
    return {"status": "error", "error_type": type(exc).__name__,
            "error": msg or type(exc).__name__}


def failed_rows(payload: dict, exc: BaseException, wall_s: float | None = None) -> list[dict]:
    """One error row per case of a point that could not run at all."""
    return [{"point": payload["point"], "case": c, **error_fields(exc), "wall_s": wall_s}
            for c in payload["cases"]]


def run_point(payload: dict) -> list[dict]:
    """Run every case of one sweep point; one row per case (plain data).

    Runs in a worker: parses the config itself and builds every object
    afresh, so points share no state. A case that raises is recorded with
    the error's type and message, and the other cases still run; a case
    whose simulation stopped on a fault keeps the metrics of the samples it
    has, with status ``fault``.
    """
    t0 = time.perf_counter()
    try:
        cfg = parse_config(payload["config"], payload["base_dir"], name=payload["name"])
    except Exception as exc:
        return failed_rows(payload, exc, time.perf_counter() - t0)
    return case_rows(payload, cfg.cases, cache={})


def case_rows(payload: dict, cases: dict, cache: dict,
              extra: Callable[[CaseRun | None], dict] | None = None, *,
              share_built: bool = False) -> list[dict]:
    """Run ``payload["cases"]`` of a parsed point's ``cases``; one row per case.

    A case that raises is an ``error`` row with the error's type and message,
    and the other cases still run; a case whose simulation stopped on a fault
    keeps the metrics of the samples it has, with status ``fault``. ``cache``
    is shared by the cases (the uncompensated run doubles as the network's
    off-line training data). ``extra(run)``, given the case's
    :class:`~hybrid_impedance.experiment.run.CaseRun` (None when the case
    raised), adds columns to its row; ``wall_s`` is each case's own time.

    ``share_built``: build one ``BuiltCase`` per uncompensated run (cases that
    differ only in their compensator, name or rehearsal share it, as a case's
    compensated run already shares its own baseline's): the arm's model, the
    plant, the sampled reference and the integration-step check are made once
    per point instead of once per case. A built case holds no state of a run
    (each run resets the plant and builds its controller and sensors afresh),
    so the rows are those of building each case alone (tests/test_bench_speed.py).
    """
    from ...experiment.build import build_case
    from ...experiment.run import run_case

    built_cases: dict[str, Any] = {}
    rows = []
    for name in payload["cases"]:
        t = time.perf_counter()
        row: dict[str, Any] = {"point": payload["point"], "case": name}
        run = None
        try:
            built = None
            if share_built:
                key = cases[name].uncompensated_key()
                if key not in built_cases:
                    built_cases[key] = build_case(cases[name])
                built = built_cases[key]
            run = run_case(cases[name], cache=cache, built=built)
        except Exception as exc:
            row.update(error_fields(exc))
        else:
            fault = run.result.fault
            if fault is None:
                row.update(status="ok", error_type=None, error=None)
            else:
                row.update(status="fault", error_type=type(fault).__name__, error=str(fault))
            row.update(run.metrics)
        if extra is not None:
            row.update(extra(run))
        row["wall_s"] = time.perf_counter() - t
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------
# Executing a sweep

Done = Callable[[Any, list[dict]], None]


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: The kernel whose cache index says the compiled loop was compiled here (``kernels/loop.py``'s
#: ``run_control``; tests/test_hic_bench.py checks that it still exists: a stale name made
#: every parallel run compute its first point alone in the parent, the workers waiting).
KERNEL_PROBE = "loop.run_control"


def _kernels_cached() -> bool:
    """True when the compiled loop's kernels are in the on-disk cache already."""
    from ...cache import kernel_cache_dir  # (without importing numba here)

    return any(Path(kernel_cache_dir()).glob(f"**/{KERNEL_PROBE}-*.nbi"))


#: The BLAS thread pools' variables a worker is started with, unless the user set them.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_blas() -> Iterator[None]:
    """Start the local workers with one BLAS thread each (the user's own setting wins).

    The workers are one per core already, so a threaded BLAS in each only
    oversubscribes the cores; worse, measured here on 2 cores (2026-12-24): two
    workers each in SciPy's threaded OpenBLAS (``dgeqp3`` → ``dger_thread``, the
    ``identified`` compensator's pivoted QR) spun in ``exec_blas_async_wait`` for
    minutes without progress, so ``hic-bench --quick --workers 2`` never finished.
    """
    with environment(dict.fromkeys(BLAS_THREAD_VARIABLES, "1"), override=False):
        yield


def _run_local(payloads: list[dict], workers: int, done: Done,
               fn: Callable[[dict], list[dict]] = run_point) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: fresh interpreters that inherit no threads, locks or state of this one.
    ex = ProcessPoolExecutor(max_workers=max(1, min(workers, len(payloads))),
                             mp_context=multiprocessing.get_context("spawn"))
    try:
        with _single_threaded_blas():  # the workers are spawned on submit, with this env
            futures = {ex.submit(fn, p): p for p in payloads}
        for fut in as_completed(futures):
            p = futures[fut]
            try:
                rows = fut.result()
            except Exception as exc:  # the worker died (BrokenProcessPool) or did not unpickle
                rows = failed_rows(p, exc)
            done(p["point"], rows)
    except BaseException:
        ex.shutdown(wait=False, cancel_futures=True)
        # An interrupt stops the points under way too (their rows are not finished, so
        # nothing finished is lost): without this the workers ran on, measured, through
        # the queued points after a SIGINT sent to this process alone, and the exit
        # waited for them.
        for child in multiprocessing.active_children():
            child.terminate()
        raise
    ex.shutdown(wait=True)


def security_from_files(ca_file: str | None = None, cert: str | None = None,
                        key: str | None = None):
    """A ``distributed.Security`` for a client: TLS files given, or the Dask config's.

    Args:
        ca_file, cert, key: PEM files (the certificate authority that signed
            the cluster's certificates, this client's certificate and its
            private key). None of them: ``distributed.Security()``, which reads
            ``distributed.comm.tls.*`` from the Dask config (YAML files or
            ``DASK_DISTRIBUTED__COMM__TLS__...`` variables).

    Raises:
        ConfigError: a file is missing, or only some of the three are given.
    """
    try:
        from distributed import Security
    except ImportError:
        raise ConfigError("--scheduler", "needs dask.distributed: "
                          "pip install 'hybrid-impedance[dask]'") from None
    given = {"--tls-ca-file": ca_file, "--tls-cert": cert, "--tls-key": key}
    if not any(given.values()):
        return Security()
    for flag, path in given.items():
        if not path:
            missing = ", ".join(f for f, p in given.items() if not p)
            raise ConfigError(missing, "TLS needs all three of --tls-ca-file, --tls-cert "
                              "and --tls-key")
        if not Path(path).is_file():
            raise ConfigError(flag, f"no such file: {path}")
    return Security(tls_ca_file=ca_file, tls_client_cert=cert, tls_client_key=key,
                    require_encryption=True)


def connect(address: str, security=None):
    """A ``distributed.Client`` connected to the Dask scheduler at address.

    Args:
        address: ``tcp://host:8786`` (plain, for a trusted network or an SSH
            tunnel) or ``tls://host:8786`` (encrypted and authenticated).
        security: a ``distributed.Security``; None: the Dask config's
            (:func:`security_from_files` with no files).

    Raises:
        ConfigError: dask.distributed is not installed; a ``tls://`` address
            without a CA file and client certificate; TLS required but the
            address is not ``tls://``; no scheduler answers within 10 s.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--scheduler", "needs dask.distributed: "
                          "pip install 'hybrid-impedance[dask]'") from None
    if security is None:
        security = security_from_files()
    tls = address.startswith("tls://")
    if tls and not (security.tls_ca_file and security.tls_client_cert):
        raise ConfigError("--scheduler", f"{address} is a TLS address but no TLS files are "
                          "set: pass --tls-ca-file, --tls-cert and --tls-key, or set "
                          "distributed.comm.tls.ca-file, .client.cert and .client.key in the "
                          "Dask config (docs/sweeps.md)")
    if not tls and security.require_encryption:
        raise ConfigError("--scheduler", f"TLS is required (TLS files or "
                          f"distributed.comm.require-encryption) but {address} is not a "
                          "tls:// address")
    try:
        return Client(address, timeout=10, set_as_default=False, security=security)
    except (OSError, TimeoutError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError("--scheduler", f"cannot connect to a Dask scheduler at "
                          f"{address}: {msg}") from None


def _run_dask(payloads: list[dict], client, done: Done,
              fn: Callable[[dict], list[dict]] = run_point, prefix: str = "hic-sweep") -> None:
    from distributed import as_completed

    token = hashlib.sha1(f"{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:10]
    futures: dict = {}
    try:
        for p in payloads:
            fut = client.submit(fn, p, key=f"{prefix}-{token}-{p['point']}", pure=False)
            futures[fut.key] = (fut, p)
        for fut in as_completed([f for f, _ in futures.values()], loop=client.loop):
            p = futures[fut.key][1]
            try:
                rows = fut.result()
            except Exception as exc:  # e.g. KilledWorker, or the package missing on a worker
                rows = failed_rows(p, exc)
            done(p["point"], rows)
            fut.release()
    except BaseException:
        for fut, _ in futures.values():
            fut.cancel()
        raise


def run_payloads(payloads: list[dict], *, fn: Callable[[dict], list[dict]] = run_point,
                 workers: int | None = None, scheduler=None, progress: bool = True,
                 on_point: Done | None = None, desc: str = "", key: str = "hic-sweep",
                 bar_total: int | None = None) -> None:
    """Run ``fn`` on every payload, in local processes or on Dask; report each as it ends.

    The executor under :func:`run_sweep` and ``hic-bench``: a payload is plain
    data with a ``point`` (its id) and its ``cases``; ``fn`` (a module-level
    function, so that it pickles) turns it into rows. Local processes are
    started once and reused for every payload (each pays its start and the
    numba kernels' load once); payloads are handed out in the order given, so
    a caller that puts its longest first gets a short tail.

    Args:
        fn: the worker function (default :func:`run_point`).
        workers: local processes (default: every core this process may use).
            Ignored with ``scheduler``.
        scheduler: a Dask scheduler's address or a connected ``distributed.Client``.
        progress: show a progress bar (tqdm, on stderr) of ``bar_total`` points
            (default: the payloads).
        on_point: called in this process with (point, rows) as each payload ends;
            a worker that died or a task that failed gives error rows
            (:func:`failed_rows`).
        desc: the progress bar's label.
        key: prefix of the Dask task keys.
    """
    from tqdm.auto import tqdm

    payloads = list(payloads)
    failed = 0
    bar = tqdm(total=len(payloads) if bar_total is None else bar_total, unit="point",
               desc=desc, disable=not progress, dynamic_ncols=True, smoothing=0.1)

    def done(i, rows: list[dict]) -> None:
        nonlocal failed
        failed += any(r["status"] != "ok" for r in rows)
        bar.update(1)
        if failed:
            bar.set_postfix(failed=failed, refresh=False)
        if on_point is not None:
            on_point(i, rows)

    try:
        if not payloads:
            return
        if isinstance(scheduler, str):
            client = connect(scheduler)
            try:
                _run_dask(payloads, client, done, fn, key)
            finally:
                client.close()
        elif scheduler is not None:
            _run_dask(payloads, scheduler, done, fn, key)
        else:
            n = workers or default_workers()
            if n > 1 and len(payloads) > 1 and not _kernels_cached():
                # An empty kernel cache: the first point runs here and compiles the
                # kernels once, so that the workers load them instead of each
                # compiling the same code at the same time.
                first = payloads.pop(0)
                done(first["point"], fn(first))
            _run_local(payloads, n, done, fn)
    finally:
        bar.close()


def run_sweep(sweep: Sweep, *, workers: int | None = None, scheduler=None,
              progress: bool = True, on_point: Done | None = None) -> list[dict]:
    """Run every point of a sweep; rows sorted by point, then case (config order).

    Args:
        workers: local processes (default: every core this process may use).
            Ignored with ``scheduler``.
        scheduler: address of a Dask scheduler (``tcp://host:8786``) or a
            connected ``distributed.Client`` (see :func:`connect`): the points
            run there as independent tasks. The scheduler (it unpickles the
            tasks) and the workers need this package, and the workers the
            base config's files (URDF) at the same paths.
        progress: show a progress bar with a time estimate (tqdm, on stderr).
        on_point: called in this process with (point, rows) as each point
            completes (e.g. to append to a log).

    Returns:
        One row per point and case: ``point``, ``case``, the parameter
        columns, ``status`` (``ok``, ``fault`` or ``error``), ``error_type``,
        ``error``, the metrics, ``wall_s``.
    """
    results: dict[int, list[dict]] = {}

    def done(i: int, rows: list[dict]) -> None:
        values = sweep.points[i]
        rows = [{"point": r["point"], "case": r["case"], **values,
                 **{k: v for k, v in r.items() if k not in ("point", "case")}} for r in rows]
        results[i] = rows
        if on_point is not None:
            on_point(i, rows)

    invalid = [(i, [{"point": i, "case": c, "status": "error", "error_type": etype,
                     "error": msg, "wall_s": None} for c in sweep.cases])
               for i, (etype, msg) in sorted(sweep.invalid.items())]
    payloads = [sweep.payload(i) for i in builtin_range(len(sweep.points))
                if i not in sweep.invalid]
    for i, rows in invalid:  # recorded as failed, not run (hic-sweep warned of them)
        done(i, rows)
    run_payloads(payloads, workers=workers, scheduler=scheduler, progress=progress,
                 on_point=done, desc=sweep.name, bar_total=len(payloads))
    return [r for i in sorted(results) for r in results[i]]
