r"""A simulated FR3 that speaks libfranka's protocol, with the experiment's surface.

franky-sim (Apache-2.0; `pip install franky-sim`) runs the FR3 in MuJoCo behind
libfranka's network protocol (TCP 1337, UDP state and commands at 1 kHz
wall-clock). This module embeds it, adds a box whose face is the experiment's
surface to its scene before it starts, and logs the simulator's TRUE contact
normal force on that box after every physics step, so a client's estimate
(the momentum observer of :mod:`hybrid_impedance.plants.franka`) can be
checked against it::

    python -m hybrid_impedance.cli.franka_sim --point 0.5 0 0.44 --normal 0 0 1 \\
        --log contact.npz

It prints ``ready <host>`` once the server listens, runs until SIGINT or
SIGTERM, and rewrites the log (an ``.npz`` of one row per physics step: ``t``
(N,) the robot's time as the client reads it in ``RobotState.time``, s, NaN
while no client is connected; ``session`` (N,) which connection (the time
restarts at each); ``f_n`` (N,) the surface's normal contact force, N; ``q``
(N, 7) the arm's joint angles, rad) every second and at the end.

Only the simulator's own physics is used (franky-sim adds the robot's gravity
to the commanded torque, as a real FR3 does; it does not enforce joint,
velocity or torque limits beyond clipping the torque, and never raises a
reflex).

What is not ideal, on request: ``--sensor fr3`` gives ``tau_J`` an FR3 joint
torque sensor's white noise and constant offset (:class:`TorqueSensor`,
:data:`FR3_SENSOR`), ``--friction MU`` the surface's sliding friction. What is
never ideal, and cannot be switched off: franky-sim adds gravity from its own
Pinocchio model (``fr3_clean.urdf`` with a 0.73 kg end effector) while MuJoCo
simulates ``fr3.xml`` (:func:`gravity_models`; docs/robots.md, "A simulator
that is not ideal", has the numbers).
"""

from __future__ import annotations

import os
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SURFACE_GEOM = "hic_surface"
_MISSING = ("franky-sim is not installed: pip install 'hybrid-impedance[franka]' "
            "(or pip install franky-sim)")


def _quat_z_to(n: np.ndarray) -> list[float]:
    """A quaternion (w, x, y, z) rotating +z onto the unit vector n."""
    n = n / np.linalg.norm(n)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ n)
    if c < -1 + 1e-12:
        return [0.0, 1.0, 0.0, 0.0]
    axis = np.cross(z, n)
    w = 1.0 + c
    q = np.array([w, *axis])
    return list(q / np.linalg.norm(q))


class ContactLog:
    """The surface's normal contact force after every physics step (the simulator's truth).

    Args:
        capacity: steps kept (at 1 kHz, 600 000 = 10 min); later steps are dropped.
    """

    def __init__(self, capacity: int = 600_000):
        self.t = np.zeros(capacity)
        self.f_n = np.zeros(capacity)
        self.q = np.zeros((capacity, 7))
        self.session = np.zeros(capacity, dtype=np.int32)
        self.k = 0
        self.server = None  # franky-sim's FrankaRobotServer: the state's message id
        self._session = 0
        self._last_id = -1
        self._f6 = np.zeros(6)
        self._geom = -1
        self._qadr: np.ndarray | None = None
        self._lock = threading.Lock()

    def __call__(self, sim) -> None:
        """franky-sim's post-step callback: the normal force summed over the surface's contacts."""
        import mujoco

        m, d = sim.model, sim.data
        if self._qadr is None:
            self._geom = m.geom(SURFACE_GEOM).id
            self._qadr = np.array([m.jnt_qposadr[m.joint(f"robot0_fr3_joint{i}").id]
                                   for i in range(1, 8)])
        f = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 == self._geom or c.geom2 == self._geom:
                mujoco.mj_contactForce(m, d, i, self._f6)
                f += self._f6[0]
        k = self.k
        if k < len(self.t):
            # the robot's clock as libfranka reads it: RobotState.time is the id of
            # the state message (ms), which franky-sim resets at every connection;
            # the state sent after this step carries the current id (franky-sim
            # 1.0.4's private counter; NaN while no client is connected)
            rs = self.server
            mid = -1
            if rs is not None and rs.udp_connected:
                mid = int(getattr(rs, "_FrankaServer__message_id", -1))
            if 0 <= mid < self._last_id:
                self._session += 1
            if mid >= 0:
                self._last_id = mid
            with self._lock:
                self.t[k] = mid * 1e-3 if mid >= 0 else np.nan
                self.session[k] = self._session
                self.f_n[k] = f
                self.q[k] = d.qpos[self._qadr]
                self.k = k + 1

    def save(self, path: str | os.PathLike) -> None:
        """Write the steps so far to ``path`` (.npz, atomically: never half a file)."""
        with self._lock:
            k = self.k
            t, f, q = self.t[:k].copy(), self.f_n[:k].copy(), self.q[:k].copy()
            session = self.session[:k].copy()
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, t=t, f_n=f, q=q, session=session)
        os.replace(tmp, path)


def true_force(record: dict, log) -> np.ndarray:
    """The simulator's true normal force at each of a client's samples.

    Args:
        record: a :meth:`~hybrid_impedance.plants.franka.FrankaPlant.record`
            (its ``t``, ``robot_t0`` and ``q``).
        log: the contact log (``np.load`` of the file :func:`serve` writes).

    Returns:
        (K,) N, NaN where the log has no such sample. The connection (the
        log's ``session``) is the one whose joint angles match the record's.

    Raises:
        ValueError: no session of the log matches the record.
    """
    t_c = np.asarray(log["t"])
    ok = np.isfinite(t_c)
    t = np.round((np.asarray(record["t"]) + float(record["robot_t0"])) * 1000).astype(int)
    q = np.asarray(record["q"])
    best, best_err = None, np.inf
    for s in np.unique(np.asarray(log["session"])[ok]):
        rows = np.flatnonzero(ok & (np.asarray(log["session"]) == s))
        lut = dict(zip(np.round(t_c[rows] * 1000).astype(int).tolist(), rows.tolist(),
                       strict=True))
        js = np.array([lut.get(int(v), -1) for v in t])
        have = js >= 0
        if have.sum() < 0.9 * len(t):
            continue
        err = float(np.abs(np.asarray(log["q"])[js[have]] - q[have]).max())
        if err < best_err:
            best, best_err = js, err
    if best is None or best_err > 1e-4:
        raise ValueError("no connection of the contact log matches the record's joint angles")
    return np.where(best >= 0, np.asarray(log["f_n"])[best], np.nan)


@dataclass(frozen=True)
class TorqueSensor:
    """What a joint torque sensor adds to the true ``tau_J``: white noise and an offset.

    τ_J,measured = τ_J + b + σ ⊙ w_k, with w_k ~ N(0, I₇) drawn once per physics
    step (1 ms) from a generator seeded with ``seed``, b constant.

    Attributes:
        noise: (7,) σ per joint, N·m (RMS of the white noise at 1 kHz).
        offset: (7,) b per joint, N·m.
        seed: of the noise.
    """

    noise: tuple[float, ...] = (0.0,) * 7
    offset: tuple[float, ...] = (0.0,) * 7
    seed: int = 0

    def __post_init__(self):
        """Check the shapes and signs.

        Raises:
            ParameterError: names the field (``noise``, ``offset``).
        """
        from ..errors import ParameterError

        for name in ("noise", "offset"):
            v = getattr(self, name)
            if len(v) != 7 or not all(np.isfinite(v)):
                raise ParameterError(name, f"7 finite values (N·m, one per joint), got {v}")
        if min(self.noise) < 0:
            raise ParameterError("noise", f"must be >= 0 N·m, got {self.noise}")

    @property
    def ideal(self) -> bool:
        """No noise and no offset."""
        return not any(self.noise) and not any(self.offset)


#: An FR3's joint torque sensor, as chosen here (docs/robots.md, "A simulator that is not
#: ideal"). Franka publishes no noise or offset figure for ``tau_J`` in its FCI
#: documentation ("Robot and interface specifications", "Limits for Franka Research 3")
#: that we could find, so both are chosen from what users report of the real arm:
#: franka_ros issue #404 (2025) reads, on an arm at rest with nothing attached,
#: ``O_F_ext_hat_K`` of (1.40, -0.37, 1.72) N and 0.45 N·m, constant in a posture and
#: changing with it, and sample-to-sample changes of about 0.02 N on that (filtered)
#: estimate; Franka's answer there names the torque-offset calibration of the joints and
#: a dynamic model "averaged across many robots". A wrench of 1.7 N at the 0.5-0.8 m
#: lever of the shoulder joints is 0.8-1.4 N·m: offsets of a few tenths of a N·m per
#: joint, larger on the big joints (1-4), are that order. The white noise, 0.05 N·m on
#: joints 1-4 and 0.02 N·m on 5-7 per 1 kHz sample, is about what that 0.02 N
#: fluctuation becomes before Franka's filtering. Both are a stress test of the right
#: order, not a calibration of any one arm.
FR3_SENSOR = TorqueSensor(noise=(0.05,) * 4 + (0.02,) * 3,
                          offset=(0.35, -0.45, 0.25, 0.40, -0.12, 0.10, -0.06), seed=0)


def sensed_torque(robot, sensor: TorqueSensor) -> None:
    """Add ``sensor``'s noise and offset to the robot's ``tau_J`` (after :func:`link_side_torque`).

    One noise sample per physics step (keyed on MuJoCo's time), so every read
    of the state within a step sees the same value, as a sensor sampled once
    per millisecond. Patched on this robot instance only (its ``_get_state``).
    """
    from franky_sim.base_simulator import InnerRobotState

    if sensor.ideal:
        return
    original = robot._get_state
    rng = np.random.default_rng(sensor.seed)
    sigma, offset = np.asarray(sensor.noise), np.asarray(sensor.offset)
    last = {"t": None, "e": np.zeros(7)}

    def get_state():
        st = original()
        d = robot._data
        if d is None:
            return st
        if d.time != last["t"]:
            last["t"], last["e"] = d.time, offset + sigma * rng.standard_normal(7)
        tau = np.asarray(st.tau_j) + last["e"]
        return InnerRobotState(q=st.q, dq=st.dq, tau_j=tuple(float(v) for v in tau))

    robot._get_state = get_state


def link_side_torque(robot) -> None:
    """Make the robot's ``tau_J`` what an FR3's joint torque sensors measure: the link-side torque.

    franky-sim 1.0.4 reports as ``tau_J`` the torque it applies (the command
    plus its gravity model), i.e. on the motor side of its MuJoCo joints'
    friction (``frictionloss`` up to 1.137 N·m, viscous ``damping``) and rotor
    ``armature``. An FR3's torque sensors sit after the gearbox: they read
    the applied torque less what friction and the rotor's inertia take,
    τ_J = τ_applied + qfrc_passive + qfrc_frictionloss − armature · q̈, which
    is what the rigid-body links feel (M q̈ + C q̇ + g = τ_J + τ_ext). Patched
    on this robot instance only (its ``_get_state``).
    """
    import mujoco
    from franky_sim.base_simulator import InnerRobotState

    original = robot._get_state
    fric_type = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)

    def get_state():
        st = original()
        d, m = robot._data, robot._model
        if d is None:
            return st
        dofs = robot._dof_addrs
        fr = np.zeros(m.nv)
        for i in np.flatnonzero(d.efc_type[:d.nefc] == fric_type):
            fr[d.efc_id[i]] += d.efc_force[i]
        tau = (np.asarray(robot._applied_torques) + d.qfrc_passive[dofs] + fr[dofs]
               - m.dof_armature[dofs] * d.qacc[dofs])
        return InnerRobotState(q=st.q, dq=st.dq, tau_j=tuple(float(v) for v in tau))

    robot._get_state = get_state


@dataclass(frozen=True)
class GravityModels:
    """The FR3's gravity torques, three ways, at a set of postures (each (N, 7), N·m).

    Attributes:
        q: (N, 7) the postures, rad.
        franky: what franky-sim adds to every command: its own Pinocchio
            model, ``fr3_clean.urdf`` with a 0.73 kg end effector at
            (-0.01, 0, 0.03) m of the flange (``RobotParameters``).
        mujoco: what the simulated links need to hold still: MuJoCo's
            ``qfrc_bias`` at rest of ``fr3.xml`` (hand 0.73 kg, two 15 g
            fingers at 20 mm each), the torque a link-side sensor reads at rest.
    """

    q: np.ndarray
    franky: np.ndarray
    mujoco: np.ndarray


def gravity_models(q: np.ndarray) -> GravityModels:
    """franky-sim's gravity model against the physics it simulates, at postures q (N, 7) rad.

    At rest τ_J = g_mujoco(q) (no contact), while the arm is commanded
    τ + g_franky(q): their difference is a posture-dependent torque that no
    controller on the client asked for (a model error of franky-sim itself,
    as a real FR3's model is of the real arm).
    """
    try:
        import franky_sim
        import mujoco
        import pinocchio as pin
    except ImportError:
        raise SystemExit(_MISSING) from None
    from franky_sim.base_simulator import RobotParameters

    assets = Path(franky_sim.__file__).parent / "assets"
    q = np.atleast_2d(np.asarray(q, float))
    # franky-sim's model, built as BaseRobot.__init__ builds it
    model = pin.buildModelFromUrdf(str(assets / "fr3_clean.urdf"))
    rp = RobotParameters()
    frame = model.frames[model.getFrameId("link8")]
    model.inertias[frame.parentJoint] += frame.placement.act(pin.Inertia(
        rp.ee_mass, np.array(rp.ee_com), np.array(rp.ee_inertia).reshape((3, 3), order="F")))
    model.gravity.linear = np.array(rp.gravity)
    data = model.createData()
    # the file's meshdir ("assets") is relative to a folder franky-sim does not ship;
    # MujocoSimulator points it at assets/meshes the same way
    xml = (assets / "fr3.xml").read_text().replace('meshdir="assets"',
                                                  f'meshdir="{assets / "meshes"}"')
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    qadr = [m.jnt_qposadr[m.joint(f"fr3_joint{i}").id] for i in range(1, 8)]
    dadr = [m.jnt_dofadr[m.joint(f"fr3_joint{i}").id] for i in range(1, 8)]
    fingers = [m.jnt_qposadr[m.joint(f"finger_joint{i}").id] for i in (1, 2)]
    g_f, g_m = np.zeros_like(q), np.zeros_like(q)
    for k, qk in enumerate(q):
        g_f[k] = pin.computeGeneralizedGravity(model, data, qk)
        d.qpos[:] = 0.0
        d.qpos[qadr] = qk
        d.qpos[fingers] = 0.02  # franky-sim's default hand width 0.04 m
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        g_m[k] = d.qfrc_bias[dadr]
    return GravityModels(q=q, franky=g_f, mujoco=g_m)


def add_surface(worldbody: ET.Element, point: Sequence[float], normal: Sequence[float],
                half_size: Sequence[float] = (0.25, 0.35), thickness: float = 0.1,
                solref: Sequence[float] | None = None, friction: float = 0.0) -> None:
    """Add a fixed box whose +normal face is the plane through ``point`` (world, m).

    Args:
        worldbody: franky-sim's MJCF ``worldbody`` element (before the simulator starts).
        point: (3,) a point of the surface, m.
        normal: (3,) its outward normal (the side the arm is on).
        half_size: the face's half extents, m.
        thickness: the box's depth behind the face, m.
        solref: MuJoCo's (time constant s, damping ratio) of the contact
            (None: MuJoCo's default, 0.02 s, 1).
        friction: the surface's sliding friction coefficient, taken over the
            finger pads' (``priority="1"``); 0 (default) is a frictionless
            contact (``condim="1"``), as the experiment's wall model.
    """
    p = np.asarray(point, float)
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    centre = p - 0.5 * thickness * n
    body = ET.SubElement(worldbody, "body", name="hic_surface_body",
                         pos=" ".join(f"{v:.6g}" for v in centre),
                         quat=" ".join(f"{v:.9g}" for v in _quat_z_to(n)))
    attrib = {"name": SURFACE_GEOM, "type": "box",
              "size": f"{half_size[0]:.6g} {half_size[1]:.6g} {0.5 * thickness:.6g}",
              "contype": "1", "conaffinity": "1", "rgba": "0.6 0.5 0.4 1", "priority": "1",
              "condim": "1" if friction == 0 else "3",
              "friction": f"{max(friction, 0.0):.6g} 0.005 0.0001"}
    if solref is not None:
        attrib["solref"] = f"{solref[0]:.6g} {solref[1]:.6g}"
    ET.SubElement(body, "geom", attrib)


def serve(point: Sequence[float], normal: Sequence[float], log_path: str | os.PathLike | None,
          ready=None, stop: threading.Event | None = None,
          initial_q: Sequence[float] | None = None, tau_j: str = "link",
          solref: Sequence[float] | None = None, friction: float = 0.0,
          sensor: TorqueSensor | None = None) -> None:
    """Run franky-sim with the surface until ``stop`` is set (or SIGINT/SIGTERM in the main thread).

    Args:
        point, normal: the surface (see :func:`add_surface`).
        log_path: where the contact log goes (None: not written).
        ready: called with the server's host once it listens.
        stop: set it to end the server.
        initial_q: (7,) the arm's initial joint angles, rad (franky-sim's
            default when None).
        tau_j: ``link`` (the FR3's torque sensors: :func:`link_side_torque`)
            or ``applied`` (franky-sim's own: the applied torque).
        solref, friction: the surface's contact (see :func:`add_surface`).
        sensor: the torque sensor's noise and offset on ``tau_J`` (None: ideal).
    """
    try:
        from franky_sim import SimulationServer
        from franky_sim.mujoco_simulator import MujocoSimulator
    except ImportError:
        raise SystemExit(_MISSING) from None
    stop = stop or threading.Event()
    log = ContactLog()
    with MujocoSimulator() as sim:
        robot = sim.add_robot() if initial_q is None else sim.add_robot(
            initial_q=tuple(float(v) for v in initial_q))
        if tau_j == "link":
            link_side_torque(robot)
        if sensor is not None:
            sensed_torque(robot, sensor)
        add_surface(sim.worldbody, point, normal, solref=solref, friction=friction)
        sim.register_post_step_callback(log)
        with SimulationServer(sim) as server:
            log.server = server.robot_servers[0]
            server.run_async()
            if ready is not None:
                ready(robot.hostname)
            last = time.monotonic()
            while not stop.wait(0.05):
                if log_path is not None and time.monotonic() - last > 1.0:
                    log.save(log_path)
                    last = time.monotonic()
        if log_path is not None:
            log.save(log_path)
