"""What every command line shares: one stderr line and an exit code for what it raises."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Callable

from .._version import __version__
from ..errors import HybridImpedanceError

REPORT = "please report it with your config at the project's issue tracker"


def add_version(parser: argparse.ArgumentParser) -> None:
    """``--version``: print ``hybrid-impedance X.Y.Z`` (the package's ``__version__``) and exit."""
    parser.add_argument("--version", action="version", version=f"hybrid-impedance {__version__}")


def add_shipped_argument(parser: argparse.ArgumentParser, dest: str, kind: str,
                         help: str) -> None:
    """The command's file argument, which may also name a shipped file, and ``--list``."""
    parser.add_argument(dest, nargs="?", help=help)
    parser.add_argument("--list", action="store_true",
                        help=f"list the shipped {kind}s (name and description) and exit")


def listed(parser: argparse.ArgumentParser, args: argparse.Namespace, dest: str,
           kind: str) -> bool:
    """True when ``--list`` printed the shipped files of ``kind`` (``config`` or ``sweep``).

    Without ``--list`` the file argument ``dest`` is required (argparse's usage error).
    """
    if args.list:
        from ..schema.config import shipped_list

        print(shipped_list(kind))
        return True
    if getattr(args, dest) is None:
        parser.error(f"the following arguments are required: {dest} (or --list)")
    return False


def _save_traceback(prog: str) -> str:
    """Write the current exception's traceback to a file; '' if that fails."""
    import tempfile
    import traceback

    try:
        fd, path = tempfile.mkstemp(prefix=f"{prog}-traceback-", suffix=".txt")
        with open(fd, "w") as f:
            f.write(f"{prog} {' '.join(sys.argv[1:])}\n\n{traceback.format_exc()}")
    except OSError:
        return ""
    return f" (attach the traceback in {path})"


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def guarded_main(prog: str, run_fn: Callable[[list[str] | None], int],
                 argv: list[str] | None, interrupted: str) -> int:
    """Run a command line; turn what it raises into one stderr line and an exit code.

    A user's mistake (HybridImpedanceError) its own code (2 bad
    input, 3 fault), Ctrl-C or SIGTERM 130, an internal bug 1 with its
    traceback saved to a file named in the message.
    """
    # A polite kill (SIGTERM, as sent by a batch scheduler) stops like Ctrl-C.
    previous = None
    if threading.current_thread() is threading.main_thread() \
            and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        previous = signal.signal(signal.SIGTERM, _sigterm)
    try:
        code = run_fn(argv)
    except HybridImpedanceError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except KeyboardInterrupt:
        print(f"{prog}: {interrupted}", file=sys.stderr)
        code = 130
    except Exception as exc:
        if _interrupted(exc):  # Ctrl-C/SIGTERM inside a library callback that wrapped it
            print(f"{prog}: {interrupted}", file=sys.stderr)
            code = 130
        else:  # an internal bug, not the user's mistake
            msg = " ".join(f"{type(exc).__name__}: {exc}".split())  # one line
            print(f"{prog}: internal error: {msg}; {REPORT}{_save_traceback(prog)}",
                  file=sys.stderr)
            code = 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return code


def _interrupted(exc: BaseException) -> bool:
    """Whether exc was caused by a KeyboardInterrupt.

    pydantic turns an exception raised in a serializer (a Ctrl-C landing
    while a config is dumped) into a ``PydanticSerializationError`` whose
    cause is the interrupt, or (pydantic-core, from a function serializer) whose
    message only names it ("Error calling function `f`: KeyboardInterrupt:"):
    still an interrupt, not a bug.
    """
    seen = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        if type(cur).__name__ == "PydanticSerializationError" and \
                ": KeyboardInterrupt" in str(cur):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


