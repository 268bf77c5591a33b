"""Robot models: a URDF loaded into Pinocchio, its kinematic state, its estimate.

Conventions: joint vectors are (n,) with n = ``model.nv``; Jacobians are
expressed at the tool frame's origin in world axes (Pinocchio's
``LOCAL_WORLD_ALIGNED``), rows ``[v_x, v_y, v_z, w_x, w_y, w_z]``; positions in
m, angles in rad, torques in N·m.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import (
    FrameNotFoundError,
    InertiaError,
    JointNotFoundError,
    ParameterError,
    URDFError,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class Friction:
    """Joint friction d(q̇) of eq 1: viscous plus Coulomb, smooth near zero.

    ``d(q̇) = viscous ⊙ q̇ + coulomb ⊙ tanh(q̇ / smoothing_velocity)``.

    Attributes:
        viscous: (n,) viscous coefficients, N·m·s/rad.
        coulomb: (n,) Coulomb levels, N·m.
        smoothing_velocity: velocity, rad/s, below which the Coulomb term is
            smoothed (the tanh keeps the plant's right-hand side Lipschitz, so
            RK4 stays accurate at a fixed step).
    """

    viscous: float | list[float] | np.ndarray = 0.0
    coulomb: float | list[float] | np.ndarray = 0.0
    smoothing_velocity: float = 0.01

    def __post_init__(self):
        for name in ("viscous", "coulomb"):
            if not np.all(np.asarray(getattr(self, name), dtype=float) >= 0):
                raise ParameterError(name, f"must be non-negative, got {getattr(self, name)}")
        if not self.smoothing_velocity > 0:
            raise ParameterError("smoothing_velocity",
                                 f"must be positive, got {self.smoothing_velocity}")

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torque d(q̇), (n,) N·m, that opposes the joint velocity dq (n,)."""
        tau = self.viscous * dq + self.coulomb * np.tanh(dq / self.smoothing_velocity)
        return tau  # type: ignore[return-value]  # an array: dq is one

    @classmethod
    def none(cls, n: int) -> Friction:
        """No friction on n joints."""
        return cls(np.zeros(n), np.zeros(n))


@dataclass
class KinematicState:
    """A joint state with the terms a model-based controller needs, computed once.

    Attributes:
        q: (n,) joint positions, rad.
        dq: (n,) joint velocities, rad/s.
        M: (n, n) joint-space inertia matrix.
        M_inv: (n, n) its inverse (Pinocchio's ``computeMinverse``).
        h: (n,) C(q, q̇) q̇ + g(q), N·m.
        J: (6, n) tool Jacobian, world axes at the tool origin.
        Jdot_dq: (6,) J̇ q̇, the tool's classical acceleration at q̈ = 0.
        p_world_tool: (3,) tool position in world, m.
        R_world_tool: (3, 3) tool orientation in world.
    """

    q: np.ndarray
    dq: np.ndarray
    M: np.ndarray
    M_inv: np.ndarray
    h: np.ndarray
    J: np.ndarray
    Jdot_dq: np.ndarray
    p_world_tool: np.ndarray
    R_world_tool: np.ndarray

    @property
    def v_world_tool(self) -> np.ndarray:
        """(6,) tool twist [linear; angular] in world axes at the tool origin."""
        return self.J @ self.dq


class RobotModel:
    """A Pinocchio model of an arm with a named tool frame.

    Holds its own ``pin.Data``: use one ``RobotModel`` per consumer (the plant
    and the controller's estimate each have theirs).

    Args:
        model: Pinocchio model; revolute or prismatic joints only (nq == nv).
        tool_frame: name of the frame whose origin is the tool point.
        source: where the model came from (for messages and visualization).
    """

    def __init__(
        self,
        model: pin.Model,
        tool_frame: str,
        *,
        source: UrdfSource | None = None,
    ):
        if model.nq != model.nv:
            raise URDFError(
                f"model '{model.name}' has nq = {model.nq} != nv = {model.nv}: continuous "
                "joints or floating bases are not supported; use revolute joints with limits"
            )
        if not model.existFrame(tool_frame):
            raise FrameNotFoundError(tool_frame, [f.name for f in model.frames])
        self.model = model
        self.data = model.createData()
        self.tool_frame = tool_frame
        self.tool_id = _frame_id(model, tool_frame)
        self.source = source

    @property
    def n(self) -> int:
        """Number of joint velocities (degrees of freedom)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints, in q order."""
        return list(self.model.names)[1:]

    @property
    def effort_limit(self) -> np.ndarray:
        """(n,) joint torque limits from the URDF, N·m (inf where none is given)."""
        e = np.array(self.model.effortLimit, dtype=float)
        return np.where(e > 0, e, np.inf)

    @property
    def velocity_limit(self) -> np.ndarray:
        """(n,) joint velocity limits from the URDF, rad/s (inf where none is given)."""
        v = np.array(self.model.velocityLimit, dtype=float)
        return np.where(v > 0, v, np.inf)

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint position limits, each (n,)."""
        return self.model.lowerPositionLimit.copy(), self.model.upperPositionLimit.copy()

    def state(self, q: np.ndarray, dq: np.ndarray) -> KinematicState:
        """Compute M, C q̇ + g, J and J̇ q̇ at (q, dq) (eq 1–7 ingredients)."""
        model, data, fid = self.model, self.data, self.tool_id
        pin.computeAllTerms(model, data, q, dq)
        pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, _LWA)
        # computeAllTerms runs forward kinematics with q̈ = 0, so the classical
        # acceleration of the frame is exactly J̇ q̇.
        a = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        oMf = data.oMf[fid]
        return KinematicState(
            q=q.copy(),
            dq=dq.copy(),
            M=data.M.copy(),
            M_inv=pin.computeMinverse(model, data, q).copy(),
            h=data.nle.copy(),
            J=J.copy(),
            Jdot_dq=a.copy(),
            p_world_tool=oMf.translation.copy(),
            R_world_tool=oMf.rotation.copy(),
        )

    def tool_pose(self, q: np.ndarray) -> pin.SE3:
        """Tool placement in world at q (a copy)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[self.tool_id])

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, n) tool Jacobian at q, world axes at the tool origin."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.tool_id, _LWA).copy()

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy at q, J."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Kinetic energy at (q, dq), J."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, dq))

    def perturbed(
        self,
        mass_scale: float | Sequence[float] | np.ndarray = 1.0,
        com_scale: float | Sequence[float] | np.ndarray = 1.0,
        inertia_scale: float | Sequence[float] | np.ndarray = 1.0,
    ) -> RobotModel:
        """A copy whose bodies' inertial parameters are scaled (the controller's estimate).

        Each scale is a scalar or one value per joint body (n values, in q
        order). The mass, the centre-of-mass vector (in the joint frame) and
        the rotational inertia about the centre of mass are multiplied by
        their factors. Kinematics are untouched.

        Raises:
            InertiaError: a scaled body is not physically valid.
        """
        est = self.model.copy()
        nb = est.njoints - 1
        scales = [_per_body(s, nb, name) for s, name in
                  ((mass_scale, "mass_scale"), (com_scale, "com_scale"),
                   (inertia_scale, "inertia_scale"))]
        for i in range(1, est.njoints):
            I = est.inertias[i]
            sm, sc, si = (s[i - 1] for s in scales)
            new = pin.Inertia(sm * I.mass, sc * I.lever, si * I.inertia)
            _check_inertia(new, f"{est.names[i]} body (scaled)")
            est.inertias[i] = new
        return RobotModel(est, self.tool_frame, source=self.source)


def _frame_id(model: pin.Model, name: str) -> int:
    """Index of a named frame; a link's frame wins when a joint has the same name."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    for kind in (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT):
        for i in ids:
            if model.frames[i].type == kind:
                return i
    return ids[0]


def _per_body(scale, nb: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(scale, dtype=float), (nb,)) if np.ndim(scale) == 0 \
        else np.asarray(scale, dtype=float)
    if arr.shape != (nb,):
        raise ValueError(f"{name} needs 1 or {nb} values, got {arr.size}")
    return arr


def _check_inertia(I: pin.Inertia, link: str) -> None:
    """Raise InertiaError unless I is a physically realisable rigid-body inertia."""
    m = I.mass
    if not np.isfinite(m) or m < 0:
        raise InertiaError(link, f"mass {m} is negative or not finite")
    Ic = np.asarray(I.inertia)
    if not np.all(np.isfinite(Ic)):
        raise InertiaError(link, "inertia tensor is not finite")
    if not np.allclose(Ic, Ic.T, atol=1e-12):
        raise InertiaError(link, "inertia tensor is not symmetric")
    ev = np.linalg.eigvalsh(Ic)
    tol = 1e-9 * max(1.0, float(np.max(np.abs(ev))))
    if ev[0] < -tol:
        raise InertiaError(link, f"principal moments {ev.round(6).tolist()} include a negative one")
    # The triangle inequality on principal moments: a mass distribution exists.
    if ev[0] + ev[1] < ev[2] - tol:
        raise InertiaError(
            link, f"principal moments {ev.round(6).tolist()} violate the triangle inequality")


@dataclass(frozen=True)
class UrdfSource:
    """Where a model was loaded from: the URDF path and mesh package folders."""

    path: Path
    package_dirs: tuple[Path, ...] = ()
    locked_joints: tuple[str, ...] = ()
    q_lock: tuple[float, ...] = ()


def resolve_mesh_uri(uri: str, urdf_dir: Path,
                     package_dirs: Sequence[str | os.PathLike] = ()) -> Path | None:
    """The file a URDF mesh URI names, as Pinocchio resolves it, or None if missing.

    ``package://pkg/rest`` is looked up as ``<dir>/pkg/rest`` in each of
    ``package_dirs`` and of ``ROS_PACKAGE_PATH``; ``file://`` and absolute
    paths are taken as they are; other relative paths are relative to the URDF.
    """
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        dirs = [Path(d) for d in package_dirs]
        dirs += [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
        for d in dirs:
            for cand in (d / rest, d.parent / rest):
                if cand.is_file():
                    return cand
        return None
    p = Path(uri[len("file://"):]) if uri.startswith("file://") else Path(uri)
    if not p.is_absolute():
        p = urdf_dir / p
    return p if p.is_file() else None


def example_robot_data_dir() -> Path:
    """The folder that example-robot-data's ``package://`` mesh paths resolve against.

    Raises:
        URDFError: the package is not installed.
    """
    import site
    import sysconfig

    # A virtualenv with the system's site-packages has them on site's list only.
    roots = [sysconfig.get_paths()[k] for k in ("purelib", "platlib")] + site.getsitepackages()
    for root in roots:
        share = Path(root) / "cmeel.prefix" / "share"
        if (share / "example-robot-data").is_dir():
            return share
    raise URDFError("example-robot-data is not installed (pip install example-robot-data)")


def example_robot_data_path(relative: str | os.PathLike) -> Path:
    """A file of example-robot-data's robots folder, e.g.

    ``example_robot_data_path("<name>_description/urdf/<name>.urdf")``.

    Raises:
        URDFError: the package is not installed or has no such file.
    """
    path = example_robot_data_dir() / "example-robot-data" / "robots" / relative
    if not path.exists():
        raise URDFError(f"example-robot-data has no file {relative} (looked in {path.parent})")
    return path


def load_urdf(
    path: str | os.PathLike,
    tool_frame: str,
    *,
    package_dirs: Sequence[str | os.PathLike] = (),
    locked_joints: Sequence[str] = (),
    q_lock: Sequence[float] | None = None,
) -> RobotModel:
    """Load an arm from a URDF file.

    The URDF is first read with yourdfpy, which gives a readable parse error
    and per-link inertias (Pinocchio merges fixed links, so a bad link would
    otherwise be hard to name), then built by Pinocchio with a fixed base.

    Args:
        path: URDF file.
        tool_frame: name of the tool frame (any link or frame of the URDF).
        package_dirs: folders against which ``package://`` mesh URIs resolve
            (only needed to draw meshes).
        locked_joints: joints to lock (e.g. a gripper's fingers); they are
            fixed at their value in ``q_lock`` (default: the neutral posture).
        q_lock: full configuration (nq of the unreduced model) used for locking.

    Raises:
        URDFError: missing or unparsable file, invalid inertia.
        FrameNotFoundError, JointNotFoundError: unknown names (valid ones listed).
    """
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"URDF file not found: {path}")
    text = path.read_text()
    _validate_urdf_links(path, text)
    try:
        model = pin.buildModelFromXML(text)
    except Exception as exc:  # Pinocchio raises bare RuntimeErrors/ValueErrors
        raise URDFError(f"Pinocchio cannot build {path}: {exc}") from exc
    model.name = path.stem
    if locked_joints:
        ids = []
        for name in locked_joints:
            if not model.existJointName(name):
                raise JointNotFoundError(name, list(model.names)[1:])
            ids.append(model.getJointId(name))
        q_ref = pin.neutral(model) if q_lock is None else np.asarray(q_lock, dtype=float)
        if q_ref.shape != (model.nq,):
            raise URDFError(f"q_lock needs {model.nq} values, got {q_ref.size}")
        model = pin.buildReducedModel(model, ids, q_ref)
    _check_mass_matrix(model, path)
    source = UrdfSource(
        path.resolve(),
        tuple(Path(p) for p in package_dirs),
        tuple(locked_joints),
        tuple(float(v) for v in (q_lock if q_lock is not None else ())),
    )
    return RobotModel(model, tool_frame, source=source)


def _check_mass_matrix(model: pin.Model, path: Path) -> None:
    """Raise URDFError if M(q) is singular: a joint that moves no mass or inertia.

    Each link may be valid on its own and the arm still not be simulable (a
    massless last link makes its joint's row of M zero, so forward dynamics
    divides by zero). Checked at the neutral posture: M must be positive definite.
    """
    if model.nv == 0:
        raise URDFError(f"URDF {path} has no moving joint (after locking)")
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    scale = max(1.0, float(np.max(np.abs(np.diag(M)))))
    finite = bool(np.all(np.isfinite(M)))
    if not finite or float(np.min(np.linalg.eigvalsh(M))) <= 1e-12 * scale:
        names = list(model.names)[1:]
        i = int(np.argmin(np.diag(M)))
        joint = names[i] if len(names) == model.nv else f"dof {i}"
        raise URDFError(
            f"URDF {path}: joint '{joint}' moves no mass or inertia (the mass matrix is "
            f"singular, smallest diagonal entry {np.diag(M)[i]:.3g}); give the links after it "
            "an <inertial> with positive mass and inertia")


def _parse_urdf(path: Path, text: str):
    import xml.etree.ElementTree as ET

    import yourdfpy

    # Well-formed XML first: yourdfpy would fall back to a forgiving parser and
    # quietly drop whatever follows a syntax error.
    try:
        ET.fromstring(text.encode("utf-8"))
    except ET.ParseError as exc:
        raise URDFError(f"cannot parse URDF {path}: XML syntax error: {exc}") from None
    try:
        # yourdfpy prints a notice on some inputs; keep the user's terminal clean.
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            # bytes, not str: lxml refuses a str that carries an encoding declaration
            return yourdfpy.URDF.load(
                io.BytesIO(text.encode("utf-8")), build_scene_graph=False, load_meshes=False,
                filename_handler=lambda fname: fname)
    except Exception as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise URDFError(f"cannot parse URDF {path}: {msg}") from exc


def _validate_urdf_links(path: Path, text: str) -> None:
    urdf = _parse_urdf(path, text)
    if urdf.robot is None or not urdf.robot.joints:
        raise URDFError(f"URDF {path} has no joints")
    for link in urdf.robot.links:
        inertial = link.inertial
        if inertial is None or inertial.mass is None:
            continue
        R = inertial.origin[:3, :3] if inertial.origin is not None else np.eye(3)
        Ic = np.asarray(inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)))
        _check_inertia(pin.Inertia(float(inertial.mass), np.zeros(3), R @ Ic @ R.T), link.name)
