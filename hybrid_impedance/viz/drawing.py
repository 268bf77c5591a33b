"""The meshcat objects of a scene: the arm, the wall patch, the paths and the force arrow."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as mtf
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from ..errors import URDFError
from .scene import (
    ROOT,
    CaseView,
    Layout,
    Style,
    layout,
    load_visual_model,
    rgb_int,
    rotation_y_to,
)


class Scene:
    """One case drawn in a meshcat visualizer; moves to any sample k."""

    def __init__(self, vis: meshcat.Visualizer, view: CaseView, style: Style = Style()):
        self.vis, self.view, self.style = vis, view, style
        self.model, self.geom = load_visual_model(view.robot)
        self.lay = layout(view, self.model, style)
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
            src = view.robot.source
            raise URDFError(f"cannot draw {src.path.name if src else 'the arm'}: {failed[0]}")
        self.visual_paths = [self.pviz.getViewerNodeName(g, pin.GeometryType.VISUAL)
                             for g in self.geom.geometryObjects]

        lay, s = self.lay, style
        wall = mg.Box([lay.wall_size[0], lay.wall_size[1], 0.004])
        # Front face on the contact plane: the box lies behind it.
        T_wall = lay.T_world_wall @ mtf.translation_matrix([0, 0, -0.002])
        root["wall"].set_object(wall, mg.MeshLambertMaterial(
            color=rgb_int(s.wall_rgba), opacity=s.wall_rgba[3], transparent=True))
        root["wall"].set_transform(T_wall)
        grid = _patch_grid(lay)
        root["wall_grid"].set_object(mg.LineSegments(
            mg.PointsGeometry(grid.T.astype(np.float32)),
            mg.LineBasicMaterial(color=rgb_int(s.wall_rgba), opacity=0.6, transparent=True)))

        mat = mg.MeshLambertMaterial(color=rgb_int(s.force_rgb))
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
        R = rotation_y_to(d)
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


def _patch_grid(lay: Layout, step: float = 0.1) -> np.ndarray:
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
