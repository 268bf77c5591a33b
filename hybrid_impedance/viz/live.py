"""The live view (a meshcat server on loopback), and what the CLI calls: check, play, write."""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import re
import select
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

import meshcat
import numpy as np

from .drawing import Scene
from .html import scene_commands, write_html
from .scene import CaseView, Style, VizError, load_visual_model

# --- live view -------------------------------------------------------------------------


class LiveView:
    """A meshcat server on this machine and a client that plays cases into it.

    Args:
        port: web port to serve on (None: the first free one from 7000 up).
        host: interface address the page and its websocket listen on. The
            default ``127.0.0.1`` (or ``localhost``) serves IPv4 and IPv6
            loopback only; any other address makes the scene reachable from
            that network. The ZeroMQ socket that drives the scene listens on
            127.0.0.1 whatever ``host`` is.
        style: colours and sizes.
        timeout: seconds to wait for the server to start or answer.

    Raises:
        VizError: the port is in use, or the server did not start.
    """

    def __init__(self, port: int | None = None, host: str = "127.0.0.1",
                 style: Style = Style(), timeout: float = 20.0):
        self.style = style
        self.host = host
        self._log = tempfile.TemporaryFile()
        args = [sys.executable, "-u", "-m", "hybrid_impedance.viz._server", "--host", host]
        if port is not None:
            args += ["--port", str(int(port))]
        env = dict(os.environ)
        here = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = here + os.pathsep + env.get("PYTHONPATH", "")
        # Unbuffered: select() below must see every line that is not yet read.
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self._log, env=env,
                                     start_new_session=True, bufsize=0)
        atexit.register(self.close)
        urls: dict[str, str] = {}
        out = self.proc.stdout
        assert out is not None  # stdout=PIPE
        deadline = time.monotonic() + timeout
        while len(urls) < 2:
            wait = deadline - time.monotonic()
            ready = select.select([out], [], [], max(wait, 0))[0] if wait > 0 else []
            line = out.readline().decode("utf-8", "replace").strip() \
                if ready else ""
            if not line:
                if self.proc.poll() is not None or not ready:
                    self._fail(port, timed_out=not ready)
                continue
            key, _, val = line.partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = val
        self.zmq_url, self.url = urls["zmq_url"], urls["web_url"]
        from meshcat.visualizer import ViewerWindow

        with contextlib.redirect_stdout(io.StringIO()):
            window = ViewerWindow(zmq_url=self.zmq_url, start_server=False, server_args=[])
        import zmq

        window.zmq_socket.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
        window.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.vis = meshcat.Visualizer(window=window)
        self._timeout = timeout

    def _fail(self, port, timed_out: bool = False):
        self.close()
        self._log.seek(0)
        err = self._log.read().decode("utf-8", "replace").strip().splitlines()
        last = err[-1] if err else "no output"
        if timed_out:
            last = f"no answer within the timeout ({last})"
        if "port_in_use" in last:
            raise VizError(f"port {port} is in use; pass another --viz-port, or none to "
                           "use the first free port from 7000")
        if "cannot_bind" in last:
            raise VizError(f"cannot serve the live view on {self.host!r}: it is not an "
                           "address of this machine (--viz-host takes one, e.g. 127.0.0.1)")
        raise VizError(f"the meshcat server did not start: {last}")

    @property
    def port(self) -> int:
        """The web port the server listens on."""
        m = re.search(r":(\d+)/", self.url)
        assert m is not None  # the URL the server printed
        return int(m.group(1))

    def _call(self, fn, *a):
        try:
            return fn(*a)
        except Exception as exc:
            import zmq

            if isinstance(exc, zmq.error.ZMQError):
                raise VizError(f"the meshcat server at {self.url} stopped answering "
                               f"({exc})") from None
            raise

    def show(self, view: CaseView, k: int = 0) -> Scene:
        """Draw a case at sample k; returns the scene (for :meth:`play`)."""
        scene = self._call(Scene, self.vis, view, self.style)
        self._call(scene.set_camera)
        self._call(scene.show, k)
        return scene

    def play(self, view: CaseView, speed: float = 1.0) -> float:
        """Play a case at `speed` × real time; returns the wall-clock seconds taken."""
        if not speed > 0:
            raise VizError(f"--speed must be positive, got {speed}")
        scene = self.show(view, 0)
        t, N = view.t, len(view.t)
        t0 = time.perf_counter()
        frame = 1.0 / self.style.fps
        k = 0
        while k < N - 1:
            now = (time.perf_counter() - t0) * speed + t[0]
            k = min(int(np.searchsorted(t, now, side="right")) - 1, N - 1)
            k = max(k, 0)
            self._call(scene.show, k)
            if k < N - 1:
                time.sleep(max(0.0, frame - ((time.perf_counter() - t0) % frame)))
        return time.perf_counter() - t0

    def scene_paths(self) -> list[str]:
        """Paths of the objects the server holds (what a browser would be sent)."""
        page = self._call(self.vis.static_html)
        return [c["path"] for c in scene_commands(page) if c.get("type") == "set_object"]

    def close(self) -> None:
        """Stop the server (idempotent)."""
        proc = getattr(self, "proc", None)
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc is not None and proc.stdout is not None:
            proc.stdout.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --- what the CLI calls ----------------------------------------------------------------


def check_visuals(cfg, cases: Sequence[str] | None = None) -> None:
    """Load the visual geometry of every arm of an experiment's cases.

    Done before any simulation runs, so that a missing mesh fails at once.

    Raises:
        URDFError: a mesh file is missing (named).
    """
    from ..robot.urdf import load_urdf

    seen = set()
    for name in (list(cfg.cases) if cases is None else cases):
        if name not in cfg.cases:
            continue  # run_experiment reports unknown cases with the valid names
        rc = cfg.cases[name].robot
        key = (str(rc.urdf), tuple(map(str, rc.package_dirs)), tuple(rc.locked_joints))
        if key in seen:
            continue
        seen.add(key)
        robot = load_urdf(rc.urdf, rc.tool_frame, package_dirs=rc.package_dirs,
                          locked_joints=rc.locked_joints, q_lock=rc.q_lock)
        load_visual_model(robot)


def start_live_view(port: int | None = None, host: str = "127.0.0.1") -> LiveView:
    """Start the server and print its URL (the CLI's ``--viz``, ``--viz-host``).

    A host other than loopback gets a one-line warning on stderr: anyone who
    can reach that address can open the page and watch the scene.
    """
    from ._server import is_loopback

    live = LiveView(port, host)
    if not is_loopback(host):
        print(f"hic-run: warning: the live view listens on {host}, so it is reachable from "
              "the network (no authentication); leave out --viz-host to keep it on loopback",
              file=sys.stderr, flush=True)
    print(f"meshcat live view: {live.url}  (open it in a browser)", flush=True)
    return live


def play_cases(live: LiveView, runs: Iterable, speed: float = 1.0,
               interactive: bool | None = None) -> None:
    """Play the cases of a run one after the other, then stop the server.

    Interactive (stdin is a terminal): wait for Enter before playing, and
    offer to replay; otherwise play once straight through.
    """
    interactive = sys.stdin.isatty() if interactive is None else interactive
    views = [CaseView.from_case_run(r) for r in runs]
    try:
        if interactive:
            input(f"open {live.url} in a browser, then press Enter to play ")
        while True:
            for v in views:
                print(f"playing {v.name} ({v.t[-1] - v.t[0]:.3g} s at {speed:g}× speed)",
                      flush=True)
                live.play(v, speed)
            if not interactive or input("Enter to replay, q then Enter to quit: ").strip():
                break
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        live.close()


def write_case_html(runs: Iterable, outdir: str | os.PathLike) -> list[Path]:
    """``<case>.html`` for each case run into outdir (the CLI's ``--html``)."""
    return [write_html(CaseView.from_case_run(r), Path(outdir) / f"{r.name}.html")
            for r in runs]
