"""What a scene shows: the style, a case's view and its layout; the arm's visual model."""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import HybridImpedanceError, URDFError
from ..robot.model import RobotModel
from ..robot.urdf import example_robot_data_dir, reduce_model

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
        robot: the arm (its :class:`~hybrid_impedance.robot.urdf.UrdfSource` says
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
        """The view of an :class:`~hybrid_impedance.experiment.run.CaseRun` on a plane wall.

        The wall is frictionless, so the force of the tool on it is
        ``f_contact`` along the inward normal.
        """
        sc, r = run.built, run.result
        n = np.asarray(sc.environment.normal, dtype=float)
        # logs hold joint angles; Pinocchio draws configurations (continuous joints)
        q = r.q if sc.robot.flat else np.array([sc.robot.configuration(a) for a in r.q])
        return cls(name=run.name, robot=sc.robot, t=r.t, q=q, p_tool=r.p_world,
                   p_ref=r.p_ref, f_tool=-r.f_contact[:, None] * n[None, :],
                   wall_point=np.asarray(sc.environment.point, dtype=float), wall_normal=n,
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
        full, geom = reduce_model(full, ids, q_ref, geom)
    if list(full.names)[1:] != robot.joint_names:
        raise URDFError(f"the visual model of {src.path.name} has joints "
                        f"{list(full.names)[1:]}, the simulated one {robot.joint_names}")
    return full, geom


def rotation_y_to(d: np.ndarray) -> np.ndarray:
    """A rotation taking the y axis (three.js cylinders) onto the unit vector d."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), d).toRotationMatrix()


def _nice_scale(x: float) -> float:
    """The largest of 1, 2, 5 × 10^k not above x."""
    e = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**e <= x:
            return m * 10**e
    return 10**e


def rgb_int(rgb: Sequence[float]) -> int:
    """An RGB triple in [0, 1] as meshcat's 0xRRGGBB integer."""
    r, g, b = (int(round(255 * c)) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


@dataclass
class Layout:
    """Where things go: derived once from a view."""

    target: np.ndarray          # camera target, m
    camera: np.ndarray          # camera position, m
    radius: float               # scene radius, m
    T_world_wall: np.ndarray    # (4, 4) wall patch pose (z = outward normal)
    wall_size: tuple[float, float]
    force_scale: float          # m/N
    head_length: float          # m
    shaft_radius: float         # m


def layout(view: CaseView, model: pin.Model, style: Style) -> Layout:
    """The scene's layout for one case: wall patch, camera and scales (world frame, m)."""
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
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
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
    rel = allp - target
    tan_h = 0.8 * math.tan(math.radians(37.5))
    lateral = np.maximum(np.abs(rel @ right), np.abs(rel @ up_cam))
    dist = float(np.max(rel @ d + lateral / tan_h)) + 0.05 * radius
    camera = target + d * dist

    scale = _force_scale(view, style, radius)
    return Layout(target, camera, radius, T, size, scale, 0.06 * radius, 0.012 * radius)


def _force_scale(view: CaseView, style: Style, radius: float) -> float:
    """The force arrows' scale, m/N: the style's, else the largest force at 0.8 × the radius."""
    fmax = float(np.max(np.linalg.norm(view.f_tool, axis=1))) if len(view.f_tool) else 0.0
    if style.force_scale is not None:
        return style.force_scale
    if fmax > 0:
        return _nice_scale(0.8 * radius / fmax)
    return 0.01
