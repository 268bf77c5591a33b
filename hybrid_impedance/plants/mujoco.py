"""The MuJoCo plant: the same URDF arm, MuJoCo's dynamics and contact.

The arm is loaded by MuJoCo's own URDF importer from the file the
:class:`~hybrid_impedance.robot.model.RobotModel` came from, so the dynamics are
computed independently of Pinocchio. To model the same arm as our plant:

* joints locked in the Pinocchio model are welded in MuJoCo at the same value;
* URDF joint limits are not constraints (our plant has none: the limits are
  checked by the simulation loop, which stops the run as a fault), and URDF
  ``<dynamics damping/friction>``, armature and frictionloss are zeroed: the
  project's friction model d(q̇) is the only joint friction, applied as
  ``qfrc_applied`` at every MuJoCo step (held over the step);
* the arm's own collision geoms touch nothing; a sphere of radius
  ``tool_radius`` at the tool frame and the surface's geoms (a plane, a
  cylinder, or two boxes for a step) form the only contact pairs, tuned so the
  normal force is K d + B ḋ (docs/engines.md).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from ..errors import ParameterError, URDFError
from ..robot.model import Friction, RobotModel
from ..robot.urdf import UrdfSource, example_robot_data_dir
from .actuation import ActuationSpec, Actuator
from .base import Measurement, Plant, PlantStep, checked_payload
from .contact import ContactLaw, LawWall
from .environments import Environment, FreeSpace, KelvinVoigtWall
from .options import MujocoOptions
from .surfaces import CylinderWall, SteppedWall

_INTEGRATORS = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                "euler": mujoco.mjtIntegrator.mjINT_EULER}
_TOOL_SITE, _TOOL_GEOM, _WALL_GEOM = "hic_tool", "hic_tool_sphere", "hic_wall"
_NO_STATE = np.zeros(0)
_NO_STATE.flags.writeable = False


def _resolve_mesh_uri(uri: str, urdf_dir: Path, package_dirs: list) -> Path | None:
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


def _urdf_text(source: UrdfSource) -> str:
    """The URDF with every mesh filename resolved to an absolute path.

    MuJoCo does not resolve ``package://``; unresolvable names are left for
    MuJoCo to refuse.
    """
    text = source.path.read_text()
    dirs = list(source.package_dirs)
    try:  # as hybrid_impedance's example-robot-data:// URDFs resolve their meshes
        dirs.append(example_robot_data_dir())
    except URDFError:
        pass

    def absolute(m: re.Match) -> str:
        p = _resolve_mesh_uri(m.group(2), source.path.parent, dirs)
        return m.group(0) if p is None else f'{m.group(1)}="{p}"'

    return re.sub(r'(filename)\s*=\s*"([^"]+)"', absolute, text)


def _quat_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])


def _lock_joints(spec: mujoco.MjSpec, source: UrdfSource) -> None:
    """Weld each locked joint at its value in ``q_lock`` (default 0).

    As Pinocchio's buildReducedModel does: the child body is moved to the
    joint's locked position and the joint removed.
    """
    if not source.locked_joints:
        return
    locked = set(source.locked_joints)
    for eq in list(spec.equalities):  # a URDF <mimic> of a locked joint: locked too
        if {eq.name1, eq.name2} & locked:
            spec.delete(eq)
    full = pin.buildModelFromXML(source.path.read_text())
    q_ref = np.asarray(source.q_lock, float) if source.q_lock else pin.neutral(full)
    for name in source.locked_joints:
        j = spec.joint(name)
        value = float(q_ref[full.idx_qs[full.getJointId(name)]])
        body = j.parent
        R9 = np.zeros(9)
        mujoco.mju_quat2Mat(R9, np.asarray(body.quat, float))
        R = R9.reshape(3, 3)
        axis, p = np.asarray(j.axis, float), np.asarray(j.pos, float)
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            dq = _quat_axis_angle(axis, value)
            Rj = np.zeros(9)
            mujoco.mju_quat2Mat(Rj, dq)
            # rotation about the axis through the joint's anchor p (body frame)
            body.pos = np.asarray(body.pos, float) + R @ (p - Rj.reshape(3, 3) @ p)
            q = np.zeros(4)
            mujoco.mju_mulQuat(q, np.asarray(body.quat, float), dq)
            body.quat = q
        elif j.type == mujoco.mjtJoint.mjJNT_SLIDE:
            body.pos = np.asarray(body.pos, float) + R @ (axis / np.linalg.norm(axis) * value)
        else:
            raise ParameterError("locked_joints", f"joint '{name}' is neither revolute "
                                 "nor prismatic")
        spec.delete(j)


def _contact_law(env: Environment) -> KelvinVoigtWall | None:
    """The spring-damper law of a surface MuJoCo models (None: free space)."""
    if isinstance(env, KelvinVoigtWall):
        return env
    if isinstance(env, CylinderWall | SteppedWall):
        return env.contact  # type: ignore[return-value]  # checked by _check_mujoco_contact
    return None


def _check_mujoco_contact(env: Environment) -> None:
    """Refuse, by name, a surface MuJoCo's native contact cannot model."""
    name = type(env).__name__
    law = env.law if isinstance(env, LawWall) else getattr(env, "contact", None)
    if isinstance(law, ContactLaw):  # a contact law written in Python (a plug-in's)
        raise ParameterError("law", f"the contact law {type(law).__name__} is not a MuJoCo "
                             f"contact: {law.mujoco_refusal}")
    if isinstance(env, CylinderWall | SteppedWall):
        if not isinstance(env.contact, KelvinVoigtWall):
            raise ParameterError("environment", f"{name} with a "
                                 f"{type(env.contact).__name__} contact is not a MuJoCo "
                                 "contact; give it a spring-damper (kelvin_voigt) contact")
        if isinstance(env, CylinderWall) and env.concave:
            raise ParameterError("environment", "a concave CylinderWall (pressed from "
                                 "inside) is not a MuJoCo geom; MuJoCo's cylinders are solid")
    elif not isinstance(env, KelvinVoigtWall | FreeSpace):
        raise ParameterError("environment", f"{name} is not a MuJoCo contact; use "
                             "wall.model: kelvin_voigt with plant.engine: mujoco")


_FAR = 50.0  # m: half-extent of a surface's geom, beyond any arm's reach


def _surface_geoms(env: Environment, lift: float) -> list[dict]:
    """MuJoCo geoms of a surface, each moved ``lift`` along its outward normal, m."""
    if isinstance(env, KelvinVoigtWall):
        return [dict(name=_WALL_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
                     pos=env.point + lift * env.normal, quat=_quat_z_to(env.normal))]
    if isinstance(env, CylinderWall):
        return [dict(name=_WALL_GEOM, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                     size=[env.radius + lift, _FAR, 0], pos=env.point,
                     quat=_quat_z_to(env.axis))]
    if isinstance(env, SteppedWall):
        # two slabs, their faces on the upper and the lower plane, meeting at the step
        n, t = env.normal, env.tangent
        R = np.column_stack([t, np.cross(n, t), n])  # box axes: tangent, side, normal
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.reshape(-1))
        geoms = []
        for side, face, name in ((-1.0, 0.0, _WALL_GEOM), (1.0, env.depth, f"{_WALL_GEOM}_2")):
            centre = (env.point + (env.at + side * _FAR) * t
                      + (lift - face - 1.0) * n)  # 1 m thick, face at -face + lift
            geoms.append(dict(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                              size=[_FAR, _FAR, 1.0], pos=centre, quat=quat))
        return geoms
    return []


def _quat_z_to(n: np.ndarray) -> np.ndarray:
    """A quaternion rotating +z onto the unit vector n."""
    q = np.zeros(4)
    mujoco.mju_quatZ2Vec(q, np.asarray(n, float))
    return q


def _placement(quat_wxyz: np.ndarray, pos: np.ndarray) -> pin.SE3:
    """The placement of a MuJoCo frame (a site in its body) as a Pinocchio SE3."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, float))
    return pin.SE3(R.reshape(3, 3), np.asarray(pos, float))


def _body_inertia(mass, ipos, iquat, inertia) -> pin.Inertia:
    """A MuJoCo body's inertial parameters as a spatial inertia in the body frame."""
    R = _placement(iquat, ipos).rotation
    return pin.Inertia(float(mass), np.asarray(ipos, float), R @ np.diag(inertia) @ R.T)


def _mujoco_inertial(I: pin.Inertia) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(mass, ipos (3,), iquat (4,) w x y z, principal inertia (3,)) of a spatial inertia."""
    moments, axes = np.linalg.eigh(I.inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]  # a rotation: the principal axes, right-handed
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).reshape(-1))
    return float(I.mass), I.lever.copy(), quat, np.maximum(moments, 0.0)


class MujocoPlant(Plant):
    """The true arm and its surface in MuJoCo, behind the plant protocol.

    Args:
        robot: the arm, loaded from a URDF (its ``source`` names the file).
        friction: the joint friction d(q̇), applied at every MuJoCo step.
        environment: a :class:`~hybrid_impedance.plants.environments.KelvinVoigtWall`
            (MuJoCo's contact: a plane geom), a convex
            :class:`~hybrid_impedance.plants.surfaces.CylinderWall` (a cylinder geom) or a
            :class:`~hybrid_impedance.plants.surfaces.SteppedWall` (two box geoms meeting
            at the step), each with a spring-damper contact, or
            :class:`~hybrid_impedance.plants.environments.FreeSpace`.
        options: MuJoCo's settings.
        control_period: s; a whole number of ``options.timestep``.

    Raises:
        ParameterError: naming the plant's own parameter: ``environment`` (a
            wall MuJoCo does not model), ``timestep`` (a period that is not
            a whole number of steps), ``urdf`` (a URDF MuJoCo cannot read),
            ``locked_joints`` (a locked joint it cannot weld), ``robot`` (an
            arm without a URDF, or one MuJoCo cannot compile or orders
            differently). The builder attaches the config key.
    """

    def __init__(self, robot: RobotModel, friction: Friction, environment: Environment,
                 options: MujocoOptions | None = None, control_period: float = 1e-3,
                 actuation: ActuationSpec | None = None):
        options = options or MujocoOptions()
        self.options = options
        self.steps = options.steps_per_period(control_period)
        _check_mujoco_contact(environment)
        if robot.source is None:
            raise ParameterError("robot", "mujoco needs a robot loaded from a URDF file")
        self.robot, self.friction, self.environment = robot, friction, environment
        self.n = robot.n
        self.joint_names = tuple(robot.joint_names)
        self.n_env_states = 0
        self.model = self._compile(robot.source)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in self.joint_names])
        self._vadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in self.joint_names])
        self._site = m.site(_TOOL_SITE).id
        self._tool_geom = m.geom(_TOOL_GEOM).id
        self._integrate = {"rk4": lambda: mujoco.mj_RungeKutta(m, self.data, 4),
                           "euler": lambda: mujoco.mj_Euler(m, self.data)}.get(
            options.integrator, lambda: mujoco.mj_implicit(m, self.data))
        if not (np.array_equal(self._qadr, np.arange(self.n))
                and np.array_equal(self._vadr, np.arange(self.n))):
            raise ParameterError("robot", f"MuJoCo orders the joints of "
                                 f"{robot.source.path.name} differently from Pinocchio "
                                 f"{list(self.joint_names)}")
        # views into MjData (fetching them from MjData costs a binding call each time)
        d = self.data
        self._qpos, self._qvel, self._qacc = d.qpos, d.qvel, d.qacc
        self._qfrc_applied, self._qfrc_constraint = d.qfrc_applied, d.qfrc_constraint
        self._xpos_tool = d.site_xpos[self._site]
        self._tau = np.zeros(self.n)
        self._f6 = np.zeros(6)
        #: the actuators between the command and the joints (None: ideal)
        self.actuator = None if actuation is None or actuation.ideal \
            else Actuator(actuation, self.n)
        #: the tool body's (mass, ipos, iquat, inertia) without the payload, while one is on
        self._unloaded: tuple[np.ndarray, ...] | None = None

    # ---- building

    def _compile(self, src: UrdfSource) -> mujoco.MjModel:
        opt = self.options
        try:
            spec = mujoco.MjSpec.from_string(_urdf_text(src))
        except Exception as exc:  # MuJoCo raises bare ValueErrors
            raise ParameterError("urdf", f"MuJoCo cannot load {src.path}: "
                                 f"{str(exc).splitlines()[0]}") from None
        # URDF visuals are dropped by the parser; keep the (non-colliding) geoms added here
        spec.compiler.discardvisual = False
        _lock_joints(spec, src)
        for j in spec.joints:
            # our plant: no joint-limit constraints, the project's friction only
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            j.damping = np.zeros(3)
            j.frictionloss = 0.0
            j.armature = 0.0
            j.stiffness = np.zeros(3) if np.ndim(j.stiffness) else 0.0
        for g in spec.geoms:
            g.contype = g.conaffinity = 0  # the arm's own geoms touch nothing
        spec.option.timestep = opt.timestep
        spec.option.integrator = _INTEGRATORS[opt.integrator]
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.gravity = [0.0, 0.0, -9.81]
        self._add_contact(spec)
        try:
            model = spec.compile()
        except Exception as exc:
            raise ParameterError("robot", f"MuJoCo cannot compile {src.path.name}: "
                                 f"{str(exc).splitlines()[0]}") from None
        if model.nv != self.robot.n:
            raise ParameterError("robot", f"MuJoCo's model of {src.path.name} has "
                                 f"{model.nv} joints, Pinocchio's {self.robot.n}")
        self._set_contact_law(model)
        return model

    def _set_contact_law(self, model: mujoco.MjModel) -> None:
        """The contact pairs' solref giving f = K d + B ḋ at the model's current masses."""
        law = _contact_law(self.environment)
        if law is not None:
            # MuJoCo's contact stiffness and damping are per unit of the tool
            # body's inverse weight, computed by the compiler (or mj_setConst) from the masses
            w = float(model.body_invweight0[model.geom_bodyid[model.geom(_TOOL_GEOM).id], 0])
            i = self.options.impedance
            model.pair_solref[:] = [-law.K * (1 - i) * w, -law.B * (1 - i) * w]

    def _add_contact(self, spec: mujoco.MjSpec) -> None:
        """The only contact pair: a sphere at the tool frame and the wall's plane."""
        opt, env = self.options, self.environment
        # the tool: a site and a massless sphere at the tool frame, on the body
        # that carries the tool frame's parent joint
        pm = self.robot.model
        frame = pm.frames[self.robot.tool_id]
        X = frame.placement
        body = spec.joint(pm.names[frame.parentJoint]).parent
        quat = pin.Quaternion(X.rotation).coeffs()  # x, y, z, w
        wxyz = [quat[3], quat[0], quat[1], quat[2]]
        body.add_site(name=_TOOL_SITE, pos=X.translation, quat=wxyz)
        body.add_geom(name=_TOOL_GEOM, type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      size=[opt.tool_radius, 0, 0], pos=X.translation, contype=0,
                      conaffinity=0, mass=0.0, density=0.0, rgba=[0.9, 0.3, 0.1, 1])
        law = _contact_law(env)
        if law is None:
            return
        # contact starts where ours does: the sphere's surface, r from the tool
        # point, reaches the surface when the tool point is `offset` in front of it
        lift = law.offset - opt.tool_radius
        for geom in _surface_geoms(env, lift):
            spec.worldbody.add_geom(contype=0, conaffinity=0, **geom)
            mu = law.friction
            spec.add_pair(geomname1=_TOOL_GEOM, geomname2=geom["name"],
                          condim=3 if mu > 0 else 1, margin=0.0,
                          friction=[mu, mu, 0.005, 1e-4, 1e-4],
                          solimp=[opt.impedance, opt.impedance, 0.001, 0.5, 2])

    # ---- the protocol

    def reset(self, q0: np.ndarray, dq0: np.ndarray) -> None:
        """Put the arm at (q0, dq0) with its environment at rest."""
        m, d = self.model, self.data
        self._detach_payload()
        mujoco.mj_resetData(m, d)
        self._qpos[:] = q0
        self._qvel[:] = dq0
        self._tau = np.zeros(self.n)
        if self.actuator is not None:
            self.actuator.reset()

    def attach_payload(self, mass: float, com_tool: np.ndarray,
                       inertia_tool: np.ndarray) -> None:
        """Fix a rigid payload to the tool until :meth:`reset` (replacing one attached before).

        The body that carries the tool site takes the payload's mass: its mass,
        centre of mass and principal inertia (``body_mass``, ``body_ipos``,
        ``body_iquat``, ``body_inertia``) become those of the body and the
        payload together (a welded body of its own would be fused into its
        parent by the compiler), then ``mj_setConst`` recomputes what the
        compiler derived from the masses (the inverse weights the contact's
        solref is scaled by, which is set again).

        Args:
            mass: kg; com_tool: (3,) m, tool frame; inertia_tool: (3, 3) kg·m²
                about the payload's centre of mass, tool axes.
        """
        mass, com, inertia = checked_payload(mass, com_tool, inertia_tool)
        self._detach_payload()
        m, b, s = self.model, self.model.site_bodyid[self._site], self._site
        saved = tuple(a[b].copy() for a in (m.body_mass, m.body_ipos, m.body_iquat,
                                            m.body_inertia))
        total = _body_inertia(*saved) + _placement(m.site_quat[s], m.site_pos[s]).act(
            pin.Inertia(mass, com, inertia))
        self._set_body(b, *_mujoco_inertial(total))
        self._unloaded = saved

    def _detach_payload(self) -> None:
        """The tool body's inertial parameters as they were before :meth:`attach_payload`."""
        if self._unloaded is not None:
            self._set_body(self.model.site_bodyid[self._site], *self._unloaded)
            self._unloaded = None

    def _set_body(self, b: int, mass, ipos, iquat, inertia) -> None:
        """Body b's inertial parameters, and the constants MuJoCo derives from them."""
        m = self.model
        m.body_mass[b], m.body_ipos[b], m.body_iquat[b], m.body_inertia[b] = (
            mass, ipos, iquat, inertia)
        mujoco.mj_setConst(m, mujoco.MjData(m))  # scratch data: the run's state is left alone
        self._set_contact_law(m)

    def _apply(self, tau: np.ndarray) -> np.ndarray:
        """qfrc_applied = τ − d(q̇) at the current velocity; returns d(q̇)."""
        d = self.friction.torque(self._qvel)
        np.subtract(tau, d, out=self._qfrc_applied)
        return d

    def sense(self) -> Measurement:
        """The sensors' reading at the current instant."""
        m, d = self.model, self.data
        self._apply(self._tau)
        mujoco.mj_forward(m, d)  # the contact force of this state (not the step's last)
        F = np.zeros(3)   # force of the wall on the tool, world
        M = np.zeros(3)   # its moment about the tool point
        p_tool = self._xpos_tool
        for i in range(d.ncon):
            c = d.contact[i]
            if self._tool_geom not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(m, d, i, self._f6)
            frame = c.frame.reshape(3, 3)
            # the contact frame's force acts on geom2 (its x axis points from geom1 to geom2)
            f = frame.T @ self._f6[:3] * (1.0 if c.geom2 == self._tool_geom else -1.0)
            F += f
            M += np.cross(c.pos - p_tool, f)
        wrench = np.concatenate([-F, -M])
        f_n = float(np.sqrt(F @ F))
        env = self.environment
        pen = env.penetration(p_tool) if isinstance(
            env, KelvinVoigtWall | CylinderWall | SteppedWall) else np.nan
        return Measurement(self._qpos.copy(), self._qvel.copy(), wrench,
                           self._qfrc_constraint.copy(), f_n, pen, _NO_STATE)

    def advance(self, tau: np.ndarray, dt: float) -> PlantStep:
        """Hold tau over one control period dt; the ground truth at its start.

        With actuators (:attr:`actuator`), tau is their command and the torque
        they apply is set before every MuJoCo step (the first step's is the
        returned ``tau_applied``).
        """
        m, d = self.model, self.data
        tau = np.asarray(tau, dtype=float)
        act, applied = self.actuator, None
        if act is not None:
            act.command(tau)
            h = float(m.opt.timestep)
            tau = act.step(h, self._qpos[:self.n]).copy()
            applied = tau
        self._tau = tau.copy()
        fr = self._apply(tau)
        mujoco.mj_forward(m, d)
        ddq = self._qacc.copy()  # exact q̈(t_k) under tau
        self._integrate()                # = mj_step, its forward pass done above
        for _ in range(self.steps - 1):
            if act is not None:
                tau = act.step(h, self._qpos[:self.n])
                self._tau[:] = tau
            self._apply(tau)
            mujoco.mj_step(m, d)
        return PlantStep(ddq, fr, applied)
