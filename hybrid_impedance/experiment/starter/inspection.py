"""What a new user needs to know about an arm (``hic-init --describe``).

:func:`inspect_arm` loads the arm and reads its joints and limits, masses,
the tool frame's pose and axes at a seed posture, which tool axis points out
of the gripper, and how far the arm reaches (:class:`ArmInspection`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ...robot.model import RobotModel
from ...robot.urdf import example_robot_data_path, load_urdf

__all__ = ["ERD_PREFIX", "ArmFrames", "ArmInspection", "ToolCandidate", "inspect_arm",
           "resolve_urdf", "tool_candidates"]


ERD_PREFIX = "example-robot-data://"
#: A URDF shipped with the installed franky-sim (``franky-sim://fr3.urdf``; the config
#: keeps the URI, :func:`hybrid_impedance.plants.franka.resolve_urdf` resolves it).
FRANKY_SIM_PREFIX = "franky-sim://"
AXES = ("x", "y", "z")
"""Names of the tool frame's axes, in order."""


@dataclass(frozen=True)
class ArmInspection:
    """What :func:`inspect_arm` found (lengths m, angles rad, masses kg).

    Attributes:
        urdf: the URDF as given (a path or ``example-robot-data://...``).
        path: the file.
        tool_frame: the tool frame's name.
        locked_joints: joints held fixed.
        joint_names: the moving joints, in q order.
        continuous: the continuous (unbounded) joints.
        lower, upper: (n,) position limits, rad (m); ∓inf on continuous joints.
        effort: (n,) torque limits, N·m (inf where the URDF gives none).
        velocity: (n,) velocity limits, rad/s.
        mass: total moving mass (bodies after the base), kg.
        seed: (n,) the seed posture (zero, or the middle of a range without zero), rad.
        p_tool, R_tool: tool position (m) and orientation at the seed, world axes.
        approach: the tool axis that points out of the gripper, e.g. ``"+z"``.
        shoulder: (3,) where the arm reaches from (origin of its second joint; of
            its first on a planar arm, in the tool's plane), m.
        reach: largest shoulder-to-tool distance over random postures, m.
        plane_normal: (3,) unit normal of the plane the tool moves in (a planar
            arm: the tool's velocity has no component along it at any posture
            sampled), or None.
        prismatic: the prismatic joints (limits in m, N, m/s).
    """

    urdf: str
    path: Path
    tool_frame: str
    locked_joints: tuple[str, ...]
    joint_names: tuple[str, ...]
    continuous: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    effort: np.ndarray
    velocity: np.ndarray
    mass: float
    seed: np.ndarray
    p_tool: np.ndarray
    R_tool: np.ndarray
    approach: str
    shoulder: np.ndarray
    reach: float
    plane_normal: np.ndarray | None = None
    prismatic: tuple[str, ...] = ()

    @property
    def approach_local(self) -> np.ndarray:
        """(3,) the approach axis in the tool frame."""
        a = np.zeros(3)
        a[AXES.index(self.approach[1])] = 1.0 if self.approach[0] == "+" else -1.0
        return a

    def describe(self) -> str:
        """The inspection as a few lines of text (``hic-init --describe``)."""
        lines = [f"arm {self.path.name}: {len(self.joint_names)} moving joints, "
                 f"{self.mass:.3g} kg moving mass, tool frame '{self.tool_frame}'"
                 + (f", locked {', '.join(self.locked_joints)}" if self.locked_joints else "")]
        lines += _joint_lines(self.joint_names, self.continuous, self.lower, self.upper,
                              self.effort, self.velocity, self.prismatic)
        ax = "  ".join(f"{a} = {np.round(self.R_tool[:, i], 3).tolist()}"
                       for i, a in enumerate(AXES))
        lines += [f"seed posture {np.round(self.seed, 3).tolist()} rad: tool at "
                  f"{np.round(self.p_tool, 4).tolist()} m, tool axes in world: {ax}",
                  f"approach axis (out of the gripper): tool {self.approach} (from the last "
                  "joint towards the tool origin)",
                  f"reach: {self.reach:.3g} m from the shoulder at "
                  f"{np.round(self.shoulder, 3).tolist()} m"]
        if self.plane_normal is not None:
            lines.append("planar: the tool moves in the plane through the shoulder with normal "
                         f"{np.round(self.plane_normal, 3).tolist()} (hic-init writes a task "
                         "of one force and one impedance axis in that plane)")
        return "\n".join(lines)


def _joint_lines(names: Sequence[str], continuous: Sequence[str], lower: np.ndarray,
                 upper: np.ndarray, effort: np.ndarray, velocity: np.ndarray,
                 prismatic: Sequence[str] = ()) -> list[str]:
    """One line per moving joint: its range (or ``continuous``), effort and velocity limits."""
    lines = []
    for i, name in enumerate(names):
        m, e = ("m", "N") if name in prismatic else ("rad", "N·m")
        rng = "continuous" if name in continuous else f"[{lower[i]:.3g}, {upper[i]:.3g}] {m}"
        lines.append(f"  {name}: {rng}, effort {effort[i]:.3g} {e}, "
                     f"velocity {velocity[i]:.3g} {m}/s")
    return lines


def _prismatic(robot: RobotModel) -> tuple[str, ...]:
    """The names of the prismatic joints (their limits are in m, N and m/s)."""
    model = robot.model
    return tuple(model.names[j] for j in range(1, model.njoints)
                 if model.joints[j].shortname() in ("JointModelPX", "JointModelPY",
                                                    "JointModelPZ",
                                                    "JointModelPrismaticUnaligned"))


def _seed_posture(robot: RobotModel) -> np.ndarray:
    """(n,) zero, or the middle of a joint's range where the range excludes zero."""
    lo, hi = robot.position_limits
    bounded = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(bounded, 0.5 * (np.where(bounded, lo, 0) + np.where(bounded, hi, 0)), 0.0)
    return np.where((lo <= 0) & (hi >= 0), 0.0, mid)


def resolve_urdf(urdf: str) -> Path:
    """A URDF path, a file of example-robot-data, or one of the installed franky-sim.

    ``example-robot-data://rel``, or a relative path that is not a file here
    but is one there; ``franky-sim://fr3.urdf``.

    Raises:
        URDFError: found in neither place (names ``urdf``).
    """
    from ...errors import URDFError

    if urdf.startswith(ERD_PREFIX):
        return example_robot_data_path(urdf[len(ERD_PREFIX):])
    if urdf.startswith(FRANKY_SIM_PREFIX):
        from ...plants.franka import resolve_urdf as franky_sim_urdf

        return franky_sim_urdf(urdf)
    p = Path(urdf).expanduser()
    if p.is_file():
        return p.resolve()
    try:
        return example_robot_data_path(urdf)
    except URDFError:
        raise URDFError(f"URDF '{urdf}' is neither a file nor a file of example-robot-data "
                        "(e.g. ur_description/urdf/ur5_robot.urdf)") from None


def _approach_axis(robot: RobotModel, q: np.ndarray) -> str:
    """The tool axis out of the gripper.

    The one most aligned with the line from the nearest joint origin (> 1 cm
    away) to the tool origin.
    """
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, q)
    T = data.oMf[robot.tool_id]
    j = model.frames[robot.tool_id].parentJoint
    d = None
    while j > 0:
        d = T.translation - data.oMi[j].translation
        if np.linalg.norm(d) > 0.01:
            break
        j = model.parents[j]
    if d is None or np.linalg.norm(d) <= 0.01:
        return "+z"
    local = T.rotation.T @ d
    i = int(np.argmax(np.abs(local)))
    return ("+" if local[i] > 0 else "-") + AXES[i]


def random_configurations(robot: RobotModel, lo: np.ndarray, hi: np.ndarray, count: int,
                          rng: np.random.Generator) -> np.ndarray:
    """(count, n) joint angles drawn uniformly within [lo, hi], rad (±π where unbounded)."""
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return lo + (hi - lo) * rng.random((count, robot.n))


def inspect_arm(urdf: str, tool_frame: str, *, lock: Sequence[str] = (),
                samples: int = 2000, seed: int = 0) -> tuple[RobotModel, ArmInspection]:
    """Load an arm and inspect it (see :class:`ArmInspection`).

    Args:
        urdf: a URDF path or an example-robot-data relative path.
        tool_frame: the tool frame.
        lock: joints to hold fixed at zero (grippers, fingers).
        samples: random postures for the reach (seeded).

    Raises:
        URDFError, FrameNotFoundError, JointNotFoundError: as :func:`load_urdf`.
    """
    path = resolve_urdf(urdf)
    robot = load_urdf(path, tool_frame, locked_joints=list(lock))
    model = robot.model
    lo, hi = robot.position_limits
    seed_q = _seed_posture(robot)
    q = robot.configuration(seed_q)
    T = robot.tool_pose(q)
    approach = _approach_axis(robot, q)
    rng = np.random.default_rng(seed)
    postures = random_configurations(robot, lo, hi, samples, rng)
    normal = _plane_normal(robot, postures[:50])
    pin.forwardKinematics(model, robot.data, q)
    if normal is None:
        shoulder = robot.data.oMi[2 if model.njoints > 2 else 1].translation.copy()
    else:  # every joint turns the tool in the plane: it reaches from the first
        shoulder = robot.data.oMi[1].translation.copy()
        shoulder += normal * float(normal @ (T.translation - shoulder))
    reach = 0.0
    for a in postures:
        reach = max(reach, float(np.linalg.norm(
            robot.tool_pose(robot.configuration(a)).translation - shoulder)))
    mass = float(sum(model.inertias[i].mass for i in range(1, model.njoints)))
    names = tuple(robot.joint_names)
    shown = urdf if urdf.startswith((ERD_PREFIX, FRANKY_SIM_PREFIX)) \
        or Path(urdf).expanduser().is_file() else ERD_PREFIX + urdf
    return robot, ArmInspection(
        shown, path, tool_frame, tuple(lock), names,
        tuple(names[i] for i in robot.continuous_dofs), lo, hi, robot.effort_limit,
        robot.velocity_limit, mass, seed_q, T.translation.copy(), T.rotation.copy(),
        approach, shoulder, reach, normal, _prismatic(robot))


def _plane_normal(robot: RobotModel, postures: np.ndarray) -> np.ndarray | None:
    """The normal of the plane the tool moves in, or None when it moves in space.

    The tool's linear velocities at the sampled postures span a plane (their
    third singular value vanishes, below 1e-9 of the first) on a planar arm.
    The sign makes the largest component positive.
    """
    Jv = np.hstack([robot.tool_jacobian(robot.configuration(a))[:3] for a in postures])
    U, s, _ = np.linalg.svd(Jv)
    if s[0] <= 0 or s[2] > 1e-9 * s[0]:
        return None
    normal = U[:, 2]
    normal = normal * np.sign(normal[int(np.argmax(np.abs(normal)))])
    normal[np.abs(normal) < 1e-12] = 0.0
    return normal / np.linalg.norm(normal)


@dataclass(frozen=True)
class ToolCandidate:
    """A link that could be the tool frame (``hic-init URDF --describe`` without ``--tool``).

    Attributes:
        name: the link's name (its frame's).
        leaf: whether the link has no child link.
        parent_joint: the URDF joint whose child it is.
        parent_type: that joint's type (``fixed``, ``revolute``, ...; ``locked`` when
            it is held fixed by ``--lock``).
        moved_by: the nearest moving joint above it.
        distance: from the base (the root link's origin) at the seed posture, m.
    """

    name: str
    leaf: bool
    parent_joint: str
    parent_type: str
    moved_by: str
    distance: float

    def line(self) -> str:
        """The candidate as one line of text."""
        via = "" if self.moved_by == self.parent_joint else f", moved by '{self.moved_by}'"
        return (f"  {self.name}: {'leaf' if self.leaf else 'inner'} link, parent joint "
                f"'{self.parent_joint}' ({self.parent_type}{via}), {self.distance:.3g} m "
                "from the base")


@dataclass(frozen=True)
class ArmFrames:
    """An arm before a tool frame is chosen: its joints and the links that could be the tool.

    Attributes:
        path: the URDF file.
        locked_joints: joints held fixed.
        joint_names, continuous, lower, upper, effort, velocity, mass, seed:
            as in :class:`ArmInspection`.
        candidates: the links that move, leaf links first (those with no child
            link), each group farthest from the base first.
        prismatic: the prismatic joints (limits in m, N, m/s).
    """

    path: Path
    locked_joints: tuple[str, ...]
    joint_names: tuple[str, ...]
    continuous: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    effort: np.ndarray
    velocity: np.ndarray
    mass: float
    seed: np.ndarray
    candidates: tuple[ToolCandidate, ...]
    prismatic: tuple[str, ...] = ()

    def describe(self) -> str:
        """The arm and its tool candidates as lines of text."""
        lines = [f"arm {self.path.name}: {len(self.joint_names)} moving joints, "
                 f"{self.mass:.3g} kg moving mass"
                 + (f", locked {', '.join(self.locked_joints)}" if self.locked_joints else "")]
        lines += _joint_lines(self.joint_names, self.continuous, self.lower, self.upper,
                              self.effort, self.velocity, self.prismatic)
        leaves = sum(c.leaf for c in self.candidates)
        lines.append(f"no --tool given: {_count(len(self.candidates), 'link')} could be the "
                     f"tool ({_count(leaves, 'leaf link')}, with no child link, first; "
                     f"distances at the seed posture {np.round(self.seed, 3).tolist()} rad):")
        lines += [c.line() for c in self.candidates]
        lines.append("pass --tool FRAME with one of them to inspect the tool (pose, axes, "
                     "approach axis, reach); hold a gripper's joints fixed with --lock")
        return "\n".join(lines)


def _count(k: int, noun: str) -> str:
    return f"{k} {noun}" + ("" if k == 1 else "s")


def _urdf_tree(path: Path) -> tuple[list[str], dict[str, tuple[str, str, str]]]:
    """(links in file order, child link -> (parent link, joint name, joint type))."""
    import xml.etree.ElementTree as ET

    from ...errors import URDFError

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise URDFError(f"cannot parse URDF {path}: XML syntax error: {exc}") from None
    links = [e.get("name", "") for e in root.findall("link")]
    parent: dict[str, tuple[str, str, str]] = {}
    for j in root.findall("joint"):
        p, c = j.find("parent"), j.find("child")
        if p is not None and c is not None:
            parent[c.get("link", "")] = (p.get("link", ""), j.get("name", ""),
                                         j.get("type", ""))
    return links, parent


def tool_candidates(urdf: str, *, lock: Sequence[str] = ()) -> ArmFrames:
    """The arm's joints and the links that could be its tool frame (see :class:`ArmFrames`).

    A link that no moving joint moves (the base and what is fixed to it) is
    not a candidate.

    Raises:
        URDFError, JointNotFoundError: as :func:`load_urdf`.
    """
    from ...errors import URDFError
    from ...robot.model import frame_id

    path = resolve_urdf(urdf)
    links, parent = _urdf_tree(path)
    roots = [name for name in links if name not in parent]
    if not roots:
        raise URDFError(f"URDF {path} has no root link (every link is a joint's child)")
    robot = load_urdf(path, roots[0], locked_joints=list(lock))
    model, data = robot.model, robot.data
    seed_q = _seed_posture(robot)
    pin.framesForwardKinematics(model, data, robot.configuration(seed_q))
    base = data.oMf[frame_id(model, roots[0])].translation
    has_child = {p for p, _, _ in parent.values()}
    found = []
    for name in links:
        if name not in parent or not model.existFrame(name):
            continue
        _, joint, kind = parent[name]
        kind = "locked" if joint in lock else kind
        moved_by, up = "", name
        while up in parent and not moved_by:
            up, j, k = parent[up]
            if k != "fixed" and j not in lock:
                moved_by = j
        if not moved_by:
            continue
        found.append(ToolCandidate(name, name not in has_child, joint, kind, moved_by,
                                   float(np.linalg.norm(
                                       data.oMf[frame_id(model, name)].translation - base))))
    found.sort(key=lambda c: (not c.leaf, -c.distance))
    lo, hi = robot.position_limits
    names = tuple(robot.joint_names)
    mass = float(sum(model.inertias[i].mass for i in range(1, model.njoints)))
    return ArmFrames(path, tuple(lock), names, tuple(names[i] for i in robot.continuous_dofs),
                     lo, hi, robot.effort_limit, robot.velocity_limit, mass, seed_q,
                     tuple(found), _prismatic(robot))
