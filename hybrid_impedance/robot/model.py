"""Robot models: a Pinocchio model of the arm, its kinematic state, its estimate.

Conventions: joint vectors are (n,) with n = ``model.nv``; Jacobians are
expressed at the tool frame's origin in world axes (Pinocchio's
``LOCAL_WORLD_ALIGNED``), rows ``[v_x, v_y, v_z, w_x, w_y, w_z]``; positions in
m, angles in rad, torques in N·m.

Loading a URDF file is :mod:`hybrid_impedance.robot.urdf`:
:func:`~hybrid_impedance.robot.urdf.load_urdf`, ``example_robot_data_dir`` and
``example_robot_data_path`` are importable from :mod:`hybrid_impedance.robot`
and :mod:`hybrid_impedance` too. The model never imports its loader (the loader
imports the model). :class:`UrdfSource`, the record a model keeps of where it
was loaded from, is defined here and importable from :mod:`.urdf` as well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import (
    FrameNotFoundError,
    InertiaError,
    ParameterError,
    URDFError,
)
from ..kernels import plant as _kplant

__all__ = ["Friction", "KinematicState", "RobotModel", "UrdfSource", "check_inertia",
           "frame_id"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# bound once: RobotModel.state calls them every control period (module lookups count there)
_all_terms, _frame_placement = pin.computeAllTerms, pin.updateFramePlacement
_frame_jacobian, _frame_acceleration = pin.getFrameJacobian, pin.getFrameClassicalAcceleration


@dataclass(frozen=True)
class UrdfSource:
    """Where a model was loaded from: the URDF path and mesh package folders.

    Attributes:
        path: the URDF file.
        package_dirs: folders that its ``package://`` mesh paths resolve against.
        locked_joints: joints fixed at load (their names in the file).
        q_lock: the full configuration (nq of the unreduced model) they were
            fixed at; empty: the neutral posture.
    """

    path: Path
    package_dirs: tuple[Path, ...] = ()
    locked_joints: tuple[str, ...] = ()
    q_lock: tuple[float, ...] = ()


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

    def coefficients(self, n: int) -> np.ndarray:
        """(3, n) [b; f_c; v_s] for the compiled kernels (v_s in every column)."""
        cache = self.__dict__.get("_coef")
        if cache is None or cache.shape[1] != n:
            cache = np.empty((3, n))
            cache[0] = np.broadcast_to(np.asarray(self.viscous, float), (n,))
            cache[1] = np.broadcast_to(np.asarray(self.coulomb, float), (n,))
            cache[2] = float(self.smoothing_velocity)
            object.__setattr__(self, "_coef", cache)
        return cache

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torque d(q̇), (n,) N·m, that opposes the joint velocity dq (n,)."""
        dq = np.asarray(dq, dtype=float)
        n = dq.shape[-1] if dq.ndim else 1
        fr, rows = self.coefficients(n), np.ascontiguousarray(dq).reshape(-1, n)
        out = np.empty_like(rows)
        for v, d in zip(rows, out):  # one row unless a batch (N, n) is given
            _kplant.friction(fr[0], fr[1], fr[2, 0], v, d)
        return out.reshape(dq.shape)

    def torque_and_slope(self, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d(q̇), ∂d/∂q̇ per joint), each (n,): N·m and N·m·s/rad.

        The slope b + (f_c/v_s) sech²(q̇/v_s) is steepest at q̇ = 0 (the implicit
        step's Newton matrix).
        """
        dq = np.asarray(dq, dtype=float)
        fr, d, g = self.coefficients(dq.size), np.empty(dq.size), np.empty(dq.size)
        _kplant.friction_and_slope(fr[0], fr[1], fr[2, 0], dq, d, g)
        return d, g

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
        M: (n, n) joint-space inertia matrix (its inverse: :attr:`M_inv`).
        h: (n,) C(q, q̇) q̇ + g(q), N·m.
        J: (6, n) tool Jacobian, world axes at the tool origin.
        Jdot_dq: (6,) J̇ q̇, the tool's classical acceleration at q̈ = 0.
        p_world_tool: (3,) tool position in world, m.
        R_world_tool: (3, 3) tool orientation in world.
    """

    q: np.ndarray
    dq: np.ndarray
    M: np.ndarray
    h: np.ndarray
    J: np.ndarray
    Jdot_dq: np.ndarray
    p_world_tool: np.ndarray
    R_world_tool: np.ndarray

    @property
    def M_inv(self) -> np.ndarray:
        """(n, n) M⁻¹, computed when asked for (the control step solves with M instead)."""
        return np.linalg.inv(self.M)

    @property
    def v_world_tool(self) -> np.ndarray:
        """(6,) tool twist [linear; angular] in world axes at the tool origin."""
        return self.J @ self.dq


class RobotModel:
    """A Pinocchio model of an arm with a named tool frame.

    Holds its own ``pin.Data``: use one ``RobotModel`` per consumer (the plant
    and the controller's estimate each have theirs).

    Args:
        model: Pinocchio model with revolute, prismatic or continuous joints
            (a continuous joint's configuration is (cos θ, sin θ), so nq ≥ nv).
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
        # Continuous joints (nq = 2: cos θ, sin θ; nv = 1) are supported; a
        # floating base, a planar or spherical joint is not (an arm has none).
        continuous: list[int] = []
        bounded_q: list[int] = []
        bounded_v: list[int] = []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if jm.nq == jm.nv:
                bounded_q += range(jm.idx_q, jm.idx_q + jm.nq)
                bounded_v += range(jm.idx_v, jm.idx_v + jm.nv)
            elif jm.nq == 2 and jm.nv == 1:
                continuous.append(jm.idx_v)
            else:
                raise URDFError(
                    f"model '{model.name}': joint '{model.names[j]}' ({jm.shortname()}, "
                    f"nq = {jm.nq}, nv = {jm.nv}) is not supported; an arm's joints must be "
                    "revolute, continuous or prismatic, on a fixed base")
        if not model.existFrame(tool_frame):
            raise FrameNotFoundError(tool_frame, [f.name for f in model.frames])
        self.model = model
        self.flat = model.nq == model.nv
        #: velocity indices of the continuous (unbounded, nq = 2) joints
        self.continuous_dofs = tuple(continuous)
        self._bounded_q = np.array(bounded_q, dtype=np.intp)
        self._bounded_v = np.array(bounded_v, dtype=np.intp)
        self.data = model.createData()
        self.tool_frame = tool_frame
        self.tool_id = frame_id(model, tool_frame)
        self.source = source

    def __getstate__(self) -> dict:
        # the cached views point into this process's pin.Data: never copied or pickled
        return {k: v for k, v in self.__dict__.items() if k != "_views"}

    @property
    def n(self) -> int:
        """Number of joint velocities (degrees of freedom)."""
        return self.model.nv

    @property
    def nq(self) -> int:
        """Size of a configuration q (n, plus one per continuous joint)."""
        return self.model.nq

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The configuration (nq,) reached from q by the joint displacement v (n,), rad (m).

        ``q + v`` for revolute and prismatic joints, ``pin.integrate`` otherwise.
        """
        return q + v if self.flat else pin.integrate(self.model, q, v)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """The joint displacement (n,) from q0 to q1, rad (m).

        ``pin.difference``: on a continuous joint the shorter way round, in (−π, π].
        """
        return q1 - q0 if self.flat else pin.difference(self.model, q0, q1)

    def angles(self, q: np.ndarray) -> np.ndarray:
        """Joint angles (n,), rad (m), of a configuration q (nq,).

        A continuous joint's angle is in (−π, π]. The identity when nq = n.
        """
        return q if self.flat else pin.difference(self.model, pin.neutral(self.model), q)

    def configuration(self, angles) -> np.ndarray:
        """The configuration q (nq,) of joint angles (n,), rad (m).

        The inverse of :meth:`angles`; accepts a configuration (nq,) as it is.
        """
        a = np.asarray(angles, dtype=float)
        if self.flat or a.shape == (self.model.nq,):
            return a
        return pin.integrate(self.model, pin.neutral(self.model), a)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Q with its bounded joints clipped to their URDF position limits."""
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        if self.flat:
            return np.clip(q, lo, hi)
        q = q.copy()
        b = self._bounded_q
        q[b] = np.clip(q[b], lo[b], hi[b])
        return q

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
        """(lower, upper) joint position limits, each (n,), rad (m); ∓inf on continuous joints."""
        if self.flat:
            return self.model.lowerPositionLimit.copy(), self.model.upperPositionLimit.copy()
        lo, hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        lo[self._bounded_v] = self.model.lowerPositionLimit[self._bounded_q]
        hi[self._bounded_v] = self.model.upperPositionLimit[self._bounded_q]
        return lo, hi

    def state(self, q: np.ndarray, dq: np.ndarray, *, copy: bool = True) -> KinematicState:
        """Compute M, C q̇ + g, J and J̇ q̇ at (q, dq) (eq 1–7 ingredients).

        Args:
            q, dq: (nq,) configuration and (n,) velocity.
            copy: False gives M, h and the tool pose as live views into this
                model's ``pin.Data`` (and q, dq as passed): valid until the next
                Pinocchio call on this model, which saves the copies in a
                control loop that uses the state at once.
        """
        model, data, fid = self.model, self.data, self.tool_id
        _all_terms(model, data, q, dq)
        _frame_placement(model, data, fid)
        J = _frame_jacobian(model, data, fid, _LWA)
        # computeAllTerms runs forward kinematics with q̈ = 0, so the classical
        # acceleration of the frame is exactly J̇ q̇.
        # (a copy: the vector is a view into a temporary Motion)
        a = _frame_acceleration(model, data, fid, _LWA).vector.copy()
        try:
            M, h, p, R = self._views
        except AttributeError:  # the first call (or after unpickling): fetch them
            M, h, p, R = self.live_views()
        if copy:
            return KinematicState(q.copy(), dq.copy(), M.copy(), h.copy(), J, a,
                                  p.copy(), R.copy())
        return KinematicState(q, dq, M, h, J, a, p, R)

    def live_views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(M, C q̇ + g, tool position, tool rotation): live views into this model's ``pin.Data``.

        Pinocchio's data members are views of C++ memory, fetched once here; each
        Pinocchio call on this model updates what they show.
        """
        views = self.__dict__.get("_views")
        if views is None:
            data, oMf = self.data, self.data.oMf[self.tool_id]
            views = self._views = (data.M, data.nle, oMf.translation, oMf.rotation)
        return views

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """(n, n) joint-space inertia M(q), symmetric (Pinocchio's CRBA fills one triangle)."""
        M = pin.crba(self.model, self.data, q).copy()
        il = self.__dict__.get("_tril")
        if il is None:
            il = self._tril = np.tril_indices(self.n, -1)
        M[il] = M.T[il]
        return M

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
            check_inertia(new, f"{est.names[i]} body (scaled)")
            est.inertias[i] = new
        return RobotModel(est, self.tool_frame, source=self.source)


def frame_id(model: pin.Model, name: str) -> int:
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


def check_inertia(I: pin.Inertia, link: str) -> None:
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

