"""Seeing a run in meshcat: a live view in the browser and a standalone HTML replay.

Imports meshcat (and Pinocchio's meshcat visualizer); opt-in. The simulation
never imports this module.

A scene (:class:`CaseView`) is drawn under the meshcat path ``/meshcat/hic``:

* ``robot/visuals/<geometry>`` — the arm's URDF visuals (meshes where the URDF
  has them, primitives otherwise), drawn by
  :class:`pinocchio.visualize.MeshcatVisualizer`;
* ``wall`` — a finite translucent patch of the contact plane around the
  tool's path; its front face is the contact surface;
* ``force/shaft``, ``force/head`` — the force f_e of the tool on the surface,
  an arrow whose tip is the contact point and whose length is
  ``|f_e| × force_scale`` (hidden when there is no contact);
* ``reference`` — the reference tool path (the whole plan, from the start);
* ``tool_path`` — the tool's actual path, drawn up to the current time.

Both paths are drawn on top of everything (no depth test): on a planar arm
the path lies in the arm's plane and would otherwise hide behind its links.

:class:`LiveView` plays scenes in a meshcat server (started on a free local
port, or the port asked for) at real time or a chosen speed.
:func:`write_html` writes a scene as one self-contained HTML page that replays
the motion (a meshcat animation) with no server.
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import html as html_lib
import io
import math
import os
import re
import select
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as mtf
import numpy as np
import pinocchio as pin
import umsgpack
from meshcat.animation import Animation
from meshcat.servers.tree import SceneTree
from meshcat.servers.zmqserver import ZMQWebSocketBridge
from pinocchio.visualize import MeshcatVisualizer

from .errors import HybridImpedanceError, URDFError
from .model import RobotModel, example_robot_data_dir

ROOT = "hic"
"""Top meshcat path of everything this module draws (under ``/meshcat``)."""


class VizError(HybridImpedanceError):
    """The visualization cannot start or stopped: port in use, server gone, ..."""


@dataclass(frozen=True)
class Style:
    """Colours (RGB or RGBA in [0, 1]) and sizes of a scene.

    Attributes:
        wall_rgba: colour and opacity of the wall patch.
        force_rgb: the force arrow.
        reference_rgb: the reference path.
        tool_path_rgb: the tool's actual path.
        point_size: size of a path point, m.
        force_scale: arrow length per newton, m/N (None: chosen from the
            scene's size and the largest force, on a 1-2-5 scale).
        fps: frames per second of playback (live and HTML).
        wall_margin: margin of the wall patch around the tool's path, m.
    """

    wall_rgba: tuple[float, float, float, float] = (0.2, 0.45, 0.95, 0.35)
    force_rgb: tuple[float, float, float] = (0.85, 0.05, 0.3)
    reference_rgb: tuple[float, float, float] = (0.1, 0.65, 0.2)
    tool_path_rgb: tuple[float, float, float] = (0.08, 0.08, 0.08)
    point_size: float = 0.012
    force_scale: float | None = None
    fps: float = 30.0
    wall_margin: float = 0.15


@dataclass
class CaseView:
    """What a scene shows of one run, in world coordinates (N samples).

    Attributes:
        name: shown in titles.
        robot: the arm (its :class:`~hybrid_impedance.model.UrdfSource` says
            where to find the visual geometry).
        t: (N,) sample times, s.
        q: (N, n) joint positions, rad.
        p_tool: (N, 3) tool position, m.
        p_ref: (N, 3) reference tool position, m.
        f_tool: (N, 3) force of the tool on the surface (f_e), N.
        wall_point: (3,) a point of the contact plane, m.
        wall_normal: (3,) its outward normal (towards the robot).
        wall_tangent: (3,) an in-plane direction for the patch's edges
            (None: any).
    """

    name: str
    robot: RobotModel
    t: np.ndarray
    q: np.ndarray
    p_tool: np.ndarray
    p_ref: np.ndarray
    f_tool: np.ndarray
    wall_point: np.ndarray
    wall_normal: np.ndarray
    wall_tangent: np.ndarray | None = None

    @classmethod
    def from_case_run(cls, run) -> CaseView:
        """The view of an :class:`~hybrid_impedance.experiment.CaseRun` on a plane wall.

        The wall is frictionless, so the force of the tool on it is
        ``f_contact`` along the inward normal.
        """
        sc, r = run.scenario, run.result
        n = np.asarray(sc.wall.normal, dtype=float)
        # logs hold joint angles; Pinocchio draws configurations (continuous joints)
        q = r.q if sc.robot.flat else np.array([sc.robot.configuration(a) for a in r.q])
        return cls(name=run.name, robot=sc.robot, t=r.t, q=q, p_tool=r.p_world,
                   p_ref=r.p_ref, f_tool=-r.f_contact[:, None] * n[None, :],
                   wall_point=np.asarray(sc.wall.point, dtype=float), wall_normal=n,
                   wall_tangent=sc.task.R_world_task[:, 0].copy())

    def __post_init__(self):
        N = len(self.t)
        if N == 0:
            raise VizError(f"case '{self.name}' has no samples to show")
        for key, shape in (("q", (N, self.robot.n)), ("p_tool", (N, 3)), ("p_ref", (N, 3)),
                           ("f_tool", (N, 3))):
            got = np.shape(getattr(self, key))
            if got != shape:
                raise VizError(f"CaseView.{key} must be {shape}, got {got}")
        nrm = np.linalg.norm(self.wall_normal)
        if not nrm > 0:
            raise VizError("the wall normal must be non-zero")
        self.wall_normal = np.asarray(self.wall_normal, float) / nrm


# --- geometry --------------------------------------------------------------------------

_MESH_MISSING = re.compile(r"Mesh (.+?) could not be found")


def load_visual_model(robot: RobotModel) -> tuple[pin.Model, pin.GeometryModel]:
    """The arm's kinematic model and URDF visual geometry, as the simulation reduced it.

    The URDF is parsed again with its visual elements; joints the model locked
    (e.g. a gripper's fingers) are locked the same way, so the returned model
    has the same joints, in the same order, as ``robot.model``.

    ``package://`` URIs resolve against the source's package dirs; a URDF
    inside example-robot-data also resolves against that package's folder.

    Raises:
        URDFError: the model has no URDF source, a mesh file is missing
            (named, with the folders searched), or the models disagree.
    """
    src = robot.source
    if src is None:
        raise URDFError(f"model '{robot.model.name}' has no URDF source to draw it from")
    path = str(src.path)
    dirs = [str(p) for p in src.package_dirs]
    # A URDF of example-robot-data finds its package:// meshes without being told.
    with contextlib.suppress(URDFError):
        share = example_robot_data_dir()
        if src.path.is_relative_to(share) and str(share) not in dirs:
            dirs.append(str(share))
    try:
        full = pin.buildModelFromUrdf(path)
        geom = pin.buildGeomFromUrdf(full, path, pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:
        m = _MESH_MISSING.search(str(exc))
        if m:
            where = ", ".join(dirs) if dirs else "none given (robot.package_dirs)"
            raise URDFError(f"cannot draw {src.path.name}: mesh file '{m.group(1)}' not found "
                            f"(relative to {src.path.parent}; package dirs: {where})") from None
        raise URDFError(f"cannot read the visual geometry of {src.path}: {exc}") from None
    if src.locked_joints:
        ids = [full.getJointId(name) for name in src.locked_joints]
        q_ref = np.asarray(src.q_lock, float) if src.q_lock else pin.neutral(full)
        full, geom = pin.buildReducedModel(full, geom, ids, q_ref)
    if list(full.names)[1:] != robot.joint_names:
        raise URDFError(f"the visual model of {src.path.name} has joints "
                        f"{list(full.names)[1:]}, the simulated one {robot.joint_names}")
    return full, geom


def _rotation_y_to(d: np.ndarray) -> np.ndarray:
    """A rotation taking the y axis (three.js cylinders) onto the unit vector d."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), d).toRotationMatrix()


def _nice_scale(x: float) -> float:
    """The largest of 1, 2, 5 × 10^k not above x."""
    e = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**e <= x:
            return m * 10**e
    return 10**e


def _rgb_int(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * c)) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


@dataclass
class _Layout:
    """Where things go: derived once from a view."""

    target: np.ndarray          # camera target, m
    camera: np.ndarray          # camera position, m
    radius: float               # scene radius, m
    T_world_wall: np.ndarray    # (4, 4) wall patch pose (z = outward normal)
    wall_size: tuple[float, float]
    force_scale: float          # m/N
    head_length: float          # m
    shaft_radius: float         # m


def _layout(view: CaseView, model: pin.Model, style: Style) -> _Layout:
    n = view.wall_normal
    t = view.wall_tangent
    if t is None or np.linalg.norm(t - n * (t @ n)) < 1e-9:
        t = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = t - n * (t @ n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    # Patch around the tool's path projected on the plane.
    P = np.vstack([view.p_tool, view.p_ref])
    rel = P - view.wall_point
    a, b = rel @ u, rel @ v
    m = style.wall_margin
    a0, a1 = a.min() - m, a.max() + m
    b0, b1 = b.min() - m, b.max() + m
    size = (max(a1 - a0, 0.3), max(b1 - b0, 0.3))
    centre = view.wall_point + u * (a0 + a1) / 2 + v * (b0 + b1) / 2
    centre = centre - n * ((centre - view.wall_point) @ n)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([u, v, n])
    T[:3, 3] = centre

    # Scene extent: joint origins over the run, the paths, the patch corners.
    data = model.createData()
    pts = [P]
    for k in np.linspace(0, len(view.t) - 1, min(len(view.t), 20)).astype(int):
        pin.forwardKinematics(model, data, view.q[k])
        pts.append(np.array([data.oMi[i].translation for i in range(model.njoints)]))
    for sa in (-0.5, 0.5):
        for sb in (-0.5, 0.5):
            pts.append((centre + u * sa * size[0] + v * sb * size[1])[None])
    pts = np.vstack(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.2)
    # Look at the wall's face from the robot's side, from the left of the
    # normal and a little above, so the arm's plane of motion is seen too.
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, n)
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0, 0])
    d = 0.7 * n + 1.0 * side + 0.5 * up
    d /= np.linalg.norm(d)
    # Back off until every point is inside the view: meshcat's camera has a
    # 75° vertical field; the same half-angle is used sideways (the window
    # is usually wider than tall), with a margin.
    right = np.cross(-d, up)
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-6 else u
    up_cam = np.cross(right, -d)
    rel = pts - target
    tan_h = 0.8 * math.tan(math.radians(37.5))
    lateral = np.maximum(np.abs(rel @ right), np.abs(rel @ up_cam))
    dist = float(np.max(rel @ d + lateral / tan_h)) + 0.05 * radius
    camera = target + d * dist

    fmax = float(np.max(np.linalg.norm(view.f_tool, axis=1))) if len(view.f_tool) else 0.0
    if style.force_scale is not None:
        scale = style.force_scale
    elif fmax > 0:
        scale = _nice_scale(0.8 * radius / fmax)
    else:
        scale = 0.01
    return _Layout(target, camera, radius, T, size, scale, 0.06 * radius, 0.012 * radius)


class _Scene:
    """One case drawn in a meshcat visualizer; moves to any sample k."""

    def __init__(self, vis: meshcat.Visualizer, view: CaseView, style: Style = Style()):
        self.vis, self.view, self.style = vis, view, style
        self.model, self.geom = load_visual_model(view.robot)
        self.lay = _layout(view, self.model, style)
        root = vis[ROOT]
        root.delete()
        self.root = root

        self.pviz = MeshcatVisualizer(self.model, None, self.geom)
        self.pviz.initViewer(viewer=vis)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.pviz.loadViewerModel(rootNodeName=f"{ROOT}/robot")
        failed = [str(w.message).splitlines()[0] for w in caught
                  if "geometry" in str(w.message).lower() or "mesh" in str(w.message).lower()]
        if failed:
            raise URDFError(f"cannot draw {view.robot.source.path.name}: {failed[0]}")
        self.visual_paths = [self.pviz.getViewerNodeName(g, pin.GeometryType.VISUAL)
                             for g in self.geom.geometryObjects]

        lay, s = self.lay, style
        wall = mg.Box([lay.wall_size[0], lay.wall_size[1], 0.004])
        # Front face on the contact plane: the box lies behind it.
        T_wall = lay.T_world_wall @ mtf.translation_matrix([0, 0, -0.002])
        root["wall"].set_object(wall, mg.MeshLambertMaterial(
            color=_rgb_int(s.wall_rgba), opacity=s.wall_rgba[3], transparent=True))
        root["wall"].set_transform(T_wall)
        grid = _patch_grid(lay)
        root["wall_grid"].set_object(mg.LineSegments(
            mg.PointsGeometry(grid.T.astype(np.float32)),
            mg.LineBasicMaterial(color=_rgb_int(s.wall_rgba), opacity=0.6, transparent=True)))

        mat = mg.MeshLambertMaterial(color=_rgb_int(s.force_rgb))
        root["force/shaft"].set_object(mg.Cylinder(1.0, lay.shaft_radius), mat)
        root["force/head"].set_object(
            mg.Cylinder(lay.head_length, radiusTop=0.0, radiusBottom=2.5 * lay.shaft_radius),
            mat)

        root["world_axes"].set_object(mg.triad(0.3 * lay.radius))
        ref = _decimate(view.p_ref, 2000)
        root["reference"].set_object(_points(ref, s.reference_rgb, 0.6 * s.point_size))
        self.k_shown = -1

    # Poses of everything that moves, at sample k.
    def _robot_poses(self, k: int) -> list[np.ndarray]:
        pin.forwardKinematics(self.model, self.pviz.data, self.view.q[k])
        pin.updateGeometryPlacements(self.model, self.pviz.data, self.geom, self.pviz.visual_data)
        return [self.pviz.visual_data.oMg[i].homogeneous for i in range(self.geom.ngeoms)]

    def _arrow(self, k: int) -> tuple[bool, np.ndarray, np.ndarray, float, float]:
        """(visible, shaft pose, head pose, shaft length, head scale) at sample k."""
        lay = self.lay
        f = self.view.f_tool[k]
        fn = float(np.linalg.norm(f))
        length = fn * lay.force_scale
        if not length > 1e-6:
            return False, np.eye(4), np.eye(4), 1e-6, 1e-6
        d = f / fn
        R = _rotation_y_to(d)
        tip = self.view.p_tool[k]
        head_s = min(1.0, length / lay.head_length)
        h = lay.head_length * head_s
        shaft = max(length - h, 1e-6)
        Ts = np.eye(4)
        Ts[:3, :3], Ts[:3, 3] = R, tip - d * (h + shaft / 2)
        Th = np.eye(4)
        Th[:3, :3], Th[:3, 3] = R, tip - d * h / 2
        return True, Ts, Th, shaft, head_s

    def show(self, k: int) -> None:
        """Move the live scene to sample k (sends transforms to the server)."""
        self.pviz.display(self.view.q[k])
        on, Ts, Th, shaft, head_s = self._arrow(k)
        self.root["force"].set_property("visible", on)
        if on:
            self.root["force/shaft"].set_transform(Ts @ np.diag([1.0, shaft, 1.0, 1.0]))
            self.root["force/head"].set_transform(Th @ np.diag([head_s] * 3 + [1.0]))
        if k != self.k_shown:
            path = _decimate(self.view.p_tool[:k + 1], 2000)
            self.root["tool_path"].set_object(_points(path, self.style.tool_path_rgb,
                                                      self.style.point_size))
            self.k_shown = k

    def animate(self, speed: float = 1.0) -> Animation:
        """A meshcat animation of the whole run (time in seconds of replay)."""
        view, s = self.view, self.style
        anim = Animation(default_framerate=1)  # frame numbers are seconds
        frames = _frame_samples(view.t, s.fps / speed)  # s.fps frames per replay second
        # Actual path: segments that appear at their time.
        nseg = min(len(frames), 120)
        bounds = np.linspace(0, len(frames) - 1, nseg + 1).round().astype(int)
        seg_paths = []
        for j in range(nseg):
            k0, k1 = frames[bounds[j]], frames[bounds[j + 1]]
            pts = _decimate(view.p_tool[k0:k1 + 1], 60)
            p = f"tool_path/{j:03d}"
            self.root[p].set_object(_points(pts, s.tool_path_rgb, s.point_size))
            seg_paths.append((p, view.t[k1]))
        t_prev = -np.inf
        for k in frames:
            tau = float(view.t[k] - view.t[0]) / speed
            poses = self._robot_poses(k)
            on, Ts, Th, shaft, head_s = self._arrow(k)
            with anim.at_frame(self.vis, tau) as fr:
                for path, T in zip(self.visual_paths, poses):
                    fr[path].set_transform(T)
                fr[f"{ROOT}/force"].set_property("visible", "boolean", on)
                fr[f"{ROOT}/force/shaft"].set_transform(Ts)
                fr[f"{ROOT}/force/shaft"].set_property("scale", "vector3", [1.0, shaft, 1.0])
                fr[f"{ROOT}/force/head"].set_transform(Th)
                fr[f"{ROOT}/force/head"].set_property("scale", "vector3", [head_s] * 3)
                # A segment appears once the tool has drawn it (keys only where
                # visibility changes: boolean tracks hold their value).
                for p, t_on in seg_paths:
                    on_now = bool(view.t[k] >= t_on - 1e-12)
                    if k == frames[0] or (on_now and t_prev < t_on - 1e-12):
                        fr[f"{ROOT}/{p}"].set_property("visible", "boolean", on_now)
            t_prev = float(view.t[k])
        return anim

    def set_camera(self) -> None:
        """Point the camera at the scene; light background, no floor grid."""
        lay = self.lay
        self.vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        self.vis["/Background"].set_property("bottom_color", [0.8, 0.82, 0.86])
        self.vis["/Grid"].set_property("visible", False)
        self.vis["/Axes"].set_property("visible", False)
        d = lay.camera - lay.target
        # meshcat's orbit controls always look at the world origin: move the
        # scene so that its centre is there (the scene's own axes mark the
        # world frame). The camera lives in a y-up frame: (x, y, z) is (x, z, -y).
        self.root.set_transform(mtf.translation_matrix(-lay.target))
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(d[0]), float(d[2]), float(-d[1])])


def _patch_grid(lay: _Layout, step: float = 0.1) -> np.ndarray:
    """(2k, 3) line segments of a grid on the wall patch, every `step` m."""
    T = lay.T_world_wall
    u, v, c = T[:3, 0], T[:3, 1], T[:3, 3]
    a, b = lay.wall_size[0] / 2, lay.wall_size[1] / 2
    segs = []
    for x in np.arange(-math.floor(a / step) * step, a + 1e-9, step):
        segs += [c + u * x - v * b, c + u * x + v * b]
    for y in np.arange(-math.floor(b / step) * step, b + 1e-9, step):
        segs += [c - u * a + v * y, c + u * a + v * y]
    return np.array(segs) + T[:3, 2] * 1e-4


class _OnTopPointsMaterial(mg.PointsMaterial):
    """Points drawn over everything: a path stays visible behind the arm."""

    def lower(self, object_data):
        data = super().lower(object_data)
        # Transparent objects are drawn after opaque ones; without a depth test
        # they then land on top.
        data.update({"depthTest": False, "transparent": True, "opacity": 1.0})
        return data


def _points(P: np.ndarray, rgb: Sequence[float], size: float) -> mg.Points:
    pos = np.asarray(P, np.float32).T
    col = np.tile(np.asarray(rgb, np.float32)[:, None], (1, pos.shape[1]))
    return mg.Points(mg.PointsGeometry(pos, col), _OnTopPointsMaterial(size=size))


def _decimate(P: np.ndarray, n: int) -> np.ndarray:
    """At most n rows of P, evenly spaced, first and last kept."""
    if len(P) <= n:
        return P
    return P[np.linspace(0, len(P) - 1, n).round().astype(int)]


def _frame_samples(t: np.ndarray, fps: float) -> np.ndarray:
    """Sample indices nearest to a frame grid of `fps` over t, last sample included."""
    grid = np.arange(t[0], t[-1], 1.0 / fps)
    k = np.unique(np.clip(np.searchsorted(t, grid), 0, len(t) - 1))
    return k if k.size and k[-1] == len(t) - 1 else np.append(k, len(t) - 1).astype(int)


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


def _legend(view: CaseView, lay: _Layout, style: Style) -> str:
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
    scene = _Scene(vis, view, style)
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
    from .results import atomic_write

    path = Path(path)
    atomic_write(path, render_html(view, style, speed))
    return path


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
        args = [sys.executable, "-u", "-m", "hybrid_impedance._viz_server", "--host", host]
        if port is not None:
            args += ["--port", str(int(port))]
        env = dict(os.environ)
        here = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = here + os.pathsep + env.get("PYTHONPATH", "")
        # Unbuffered: select() below must see every line that is not yet read.
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self._log, env=env,
                                     start_new_session=True, bufsize=0)
        atexit.register(self.close)
        urls = {}
        deadline = time.monotonic() + timeout
        while len(urls) < 2:
            wait = deadline - time.monotonic()
            ready = select.select([self.proc.stdout], [], [], max(wait, 0))[0] if wait > 0 else []
            line = self.proc.stdout.readline().decode("utf-8", "replace").strip() \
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
        return int(re.search(r":(\d+)/", self.url).group(1))

    def _call(self, fn, *a):
        try:
            return fn(*a)
        except Exception as exc:
            import zmq

            if isinstance(exc, zmq.error.ZMQError):
                raise VizError(f"the meshcat server at {self.url} stopped answering "
                               f"({exc})") from None
            raise

    def show(self, view: CaseView, k: int = 0) -> _Scene:
        """Draw a case at sample k; returns the scene (for :meth:`play`)."""
        scene = self._call(_Scene, self.vis, view, self.style)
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
    """Load the visual geometry of every arm of an experiment's cases, before
    any simulation runs, so that a missing mesh fails at once.

    Raises:
        URDFError: a mesh file is missing (named).
    """
    from .model import load_urdf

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
    from ._viz_server import is_loopback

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
