"""A standalone HTML replay of a case: the scene recorded as meshcat commands, one page."""

from __future__ import annotations

import base64
import html as html_lib
import os
import re
from pathlib import Path

import meshcat
import numpy as np
import umsgpack
from meshcat.servers.tree import SceneTree
from meshcat.servers.zmqserver import ZMQWebSocketBridge

from .drawing import Scene
from .scene import CaseView, Layout, Style, VizError

# --- standalone HTML ---------------------------------------------------------------------


class _Reply:
    """Stands in for the server's zmq socket: keeps the last reply."""

    def __init__(self):
        self.last = b""

    def send(self, data: bytes) -> None:
        self.last = data


class _SceneRecorder:
    """A meshcat window with no server: the scene tree the server would keep.

    It feeds meshcat's own server logic (:class:`ZMQWebSocketBridge`'s
    command handling and its static-page generation) without opening a
    socket, so the page is what ``Visualizer.static_html()`` would return.
    """

    def __init__(self):
        b = ZMQWebSocketBridge.__new__(ZMQWebSocketBridge)
        b.tree, b.websocket_pool, b.zmq_socket = SceneTree(), set(), _Reply()
        self._bridge = b

    def send(self, command) -> None:
        data = command.lower()
        self._bridge.handle_zmq([data["type"].encode(), data["path"].encode(),
                                 umsgpack.packb(data)])

    def get_scene(self) -> str:
        self._bridge.handle_zmq([b"get_scene"])
        return self._bridge.zmq_socket.last.decode("utf-8")


def scene_commands(page: str) -> list[dict]:
    """The meshcat commands embedded in a static page (or ``get_scene`` reply)."""
    out = []
    for b64 in re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', page):
        out.append(umsgpack.unpackb(base64.b64decode(b64)))
    return out


def _legend(view: CaseView, lay: Layout, style: Style) -> str:
    def swatch(rgb):
        r, g, b = (int(255 * c) for c in rgb[:3])
        return f'<span style="display:inline-block;width:12px;height:12px;' \
               f'background:rgb({r},{g},{b});margin:0 4px 0 10px;vertical-align:middle"></span>'
    fmax = float(np.max(np.linalg.norm(view.f_tool, axis=1)))
    dur = float(view.t[-1] - view.t[0])
    name = html_lib.escape(view.name)
    robot = html_lib.escape(view.robot.model.name)
    return (
        '<div id="hic-legend" style="position:fixed;left:8px;bottom:8px;padding:6px 10px;'
        'background:rgba(255,255,255,0.85);font:13px sans-serif;color:#222;'
        'border-radius:4px;pointer-events:none">'
        f'<b>{name}</b> — {robot}, {dur:.3g} s, |f<sub>e</sub>| ≤ {fmax:.3g} N<br>'
        f'{swatch(style.reference_rgb)}reference path{swatch(style.tool_path_rgb)}tool path'
        f'{swatch(style.force_rgb)}force f<sub>e</sub> on the wall '
        f'({lay.force_scale * 100:.3g} cm per N){swatch(style.wall_rgba)}wall</div>')


def render_html(view: CaseView, style: Style = Style(), speed: float = 1.0,
                loop: bool = True) -> str:
    """A self-contained HTML page replaying one case (no server needed).

    Args:
        view: the case.
        style: colours and sizes.
        speed: replay speed (1 = real time).
        loop: replay over and over (else once).

    Raises:
        URDFError: the arm's visual geometry cannot be loaded (missing mesh).
    """
    if not speed > 0:
        raise VizError(f"replay speed must be positive, got {speed}")
    vis = meshcat.Visualizer(window=_SceneRecorder())
    scene = Scene(vis, view, style)
    scene.pviz.display(view.q[0])
    scene.set_camera()
    anim = scene.animate(speed)
    vis.set_animation(anim, play=True, repetitions=10**6 if loop else 1)
    page = vis.static_html()
    page = page.replace("<title>MeshCat</title>",
                        f"<title>{html_lib.escape(view.name)} — hybrid-impedance</title>", 1)
    return page.replace("</body>", _legend(view, scene.lay, style) + "</body>", 1)


def write_html(view: CaseView, path: str | os.PathLike, style: Style = Style(),
               speed: float = 1.0) -> Path:
    """Write :func:`render_html` to path (atomically); returns the path."""
    from ..files import atomic_write

    path = Path(path)
    atomic_write(path, render_html(view, style, speed))
    return path
