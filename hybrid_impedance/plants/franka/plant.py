"""The FR3 behind the plant protocol: :class:`FrankaPlant` (see the package's docstring)."""

from __future__ import annotations

import atexit
import gc
import logging
import signal
import time
from typing import Any

import numpy as np
import pinocchio as pin

from ...errors import ParameterError, SimulationFault
from ...robot.model import RobotModel
from ...robot.momentum import MomentumObserver
from ..base import Measurement, Plant, PlantStep
from ..environments import Environment
from ..franka_options import FR3_DQ_MAX, FR3_Q_MAX, FR3_Q_MIN, FR3_TAU_MAX, FrankaOptions
from ..franka_shaping import TorqueShaper
from . import connection
from .connection import import_pylibfranka, libfranka_errors, realtime_capable
from .cycle import CompiledCycle
from .envelope import task_envelope
from .frames import pose_matrix, wrench_at_tool
from .record import CycleRecord

__all__ = ["FrankaPlant"]

_log = logging.getLogger("hybrid_impedance.plants.franka")  # the package's name: one logger
_NAN7 = np.full(7, np.nan)
_NAN7.flags.writeable = False
_NO_STATE = np.zeros(0)
_NO_STATE.flags.writeable = False
_RESTART = ("if it is franky-sim, restart it (python -m hybrid_impedance.cli.franka_sim); "
            "on a real arm, move it into range in Desk (guiding mode)")


class FrankaPlant(Plant):
    """A Franka FR3 (or franky-sim) through libfranka's torque interface, at 1 kHz.

    Args:
        robot: the NOMINAL FR3 model (7 joints, the fingers locked); the
            plant keeps its own copy (its own ``pin.Data``) for gravity and the
            observer.
        environment: the experiment's surface, used only for its normal (the
            normal force that ``Measurement.f_contact`` reports) and its
            stiffness (the approach bound); None: the force's magnitude.
        options: the robot's address, real-time mode, wrench source, limits.
        control_period: s; must be Franka's 1 ms.
        capacity: control samples the per-cycle record can hold.
        driver: a module (or object) with pylibfranka's API, in place of pylibfranka
            (None: pylibfranka itself); one with a ``probe(host, timeout,
            interrupted)`` is asked instead of the child-process probe, e.g.
            :class:`~hybrid_impedance.plants.franka.replay.ReplayDriver`.

    Raises:
        ParameterError: on ``control_period`` (not 1 ms) or ``robot`` (not 7 joints).
    """

    #: a real arm: the run's layer gives it the task (:meth:`bind_task`) and refuses an
    #: unbounded learning rule unless :attr:`unbounded_learning_allowed`
    real_robot = True

    def __init__(self, robot: RobotModel, environment: Environment | None = None,
                 options: FrankaOptions | None = None, control_period: float = 1e-3,
                 capacity: int = 120_000, driver: Any = None):
        if abs(control_period - 1e-3) > 1e-9:
            raise ParameterError("control_period", f"Franka's torque interface runs at "
                                 f"1 kHz (0.001 s), got {control_period:g} s")
        if robot.n != 7:
            raise ParameterError("robot", f"an FR3 has 7 joints, the model has {robot.n}")
        self.options = options or FrankaOptions()
        self._driver = driver
        self.nominal = RobotModel(robot.model, robot.tool_frame, source=robot.source)
        self.n = 7
        self.joint_names = tuple(robot.joint_names)
        self.n_env_states = 0
        normal = getattr(environment, "normal", None)
        self._normal = None if normal is None else np.asarray(normal, float)
        self._environment = environment
        #: the Python path's observer (``cycle: python``, the reference); the compiled
        #: cycle runs its own, on the same equations
        self.observer = MomentumObserver(self.nominal, self.options.observer_gain, 1e-3)
        #: the compiled cycle of the run (None: the Python path), made at each reset
        self.cycle: CompiledCycle | None = None
        o = self.options
        self._tau_max = np.asarray(FR3_TAU_MAX) * o.tau_margin
        self._dq_max = np.asarray(FR3_DQ_MAX) * o.dq_max_scale
        self._q_lo = np.asarray(FR3_Q_MIN) + o.q_margin
        self._q_hi = np.asarray(FR3_Q_MAX) - o.q_margin
        self._kp, self._kd = np.asarray(o.move_kp), np.asarray(o.move_kd)
        self.shadow = o.mode == "shadow"
        self.envelope = task_envelope(self.nominal, self.options, self._normal, environment)
        self.shaper = TorqueShaper(o.rate_limit, o.cutoff_frequency, o.handover_time)
        self.gravity_source = o.gravity   # ``nominal`` or ``libfranka`` once connected
        self.robot: Any = None       # pylibfranka.Robot once connected
        self.model: Any = None       # libfranka's Model
        self._ctl: Any = None        # the active torque (or, in shadow mode, joint) control
        self._pf: Any = None
        self._errors: tuple[type[BaseException], ...] = ()
        self._state: Any = None      # the last RobotState read
        self._need_read = True       # the next libfranka call must be a readOnce
        self._tare = np.zeros(6)
        self._tare_r = np.zeros(7)
        self._state_period = 1e-3   # libfranka's last readOnce period, s
        self._g = np.zeros(7)
        self._tau_J = np.zeros(7)
        self._q = self._dq = np.zeros(7)  # the last sample's state (the compiled advance's)
        self._last = np.zeros(7)     # the compiled cycle's copy of the shaper's last command
        self._wrench = np.zeros(6)
        self._hold = np.zeros(7)     # rad, the posture the hold (and shadow mode) keeps
        self._t0 = 0.0               # robot time at the run's first sample, s
        self._t_state = 0            # perf_counter_ns when readOnce returned
        self._t_read = 0             # perf_counter_ns when sense() returned
        self._t_prev_read = 0
        self._t_write = 0            # perf_counter_ns when writeOnce was called
        self._missed_run = 0
        self._signal: int | None = None
        self._old_handlers: dict[int, Any] = {}
        self._gc_was_enabled: bool | None = None
        self._closed = False
        self._k = 0
        self._rec = CycleRecord(capacity, self.options.deadline)
        self.move_time = 0.0         # s the approach move took
        self.start_error = np.nan    # rad, max |q − q0| when the run started
        self._stop_message = ""
        self._touched = False

    @property
    def unbounded_learning_allowed(self) -> bool:
        """Whether the config allows the network's unbounded on-line rule on this robot."""
        return self.options.allow_unbounded_learning

    # ------------------------------------------------------------ the envelope

    def bind_task(self, scenario) -> None:
        """Derive the safety envelope from the task the run serves (before it connects).

        From the scenario's reference (``reference.p`` (N, 3) world m,
        ``reference.v`` (N, 6), ``reference.f_d`` (N, m)) and start posture
        ``q0``, for every setting the options leave None:

        - contact-force ceiling F_c = 1.5 max|f_d| + 5 N;
        - Franka's lower force thresholds (x, y, z) max(libfranka's example's,
          F_c + ``collision_margin``), so the ceiling stops the run smoothly
          before the robot flags a collision; upper = 2 × lower (lower < upper);
          moments: libfranka's example's, upper 2 ×;
        - joint torque thresholds: libfranka's example's plus |Jᵀ [F_c n; 0]|
          at q0 (what pressing at the ceiling takes), upper 2 ×;
        - approach speed (until the first contact) v_max = F_hi / √(k m_n):
          an undamped mass m_n (the tool's effective mass along the normal n at q0,
          m_n = 1 / (nᵀ J_v M⁻¹ J_vᵀ n)) meeting a spring k at v peaks at
          v √(k m_n); F_hi the smallest upper force threshold (the reflex: the
          lower ones only flag contact), k the surface's;
        - the workspace box: the reference path's box ± ``workspace_margin``.

        Raises:
            ParameterError: on ``approach_speed`` (the reference itself approaches
                the surface faster than the bound).
        """
        self.envelope = task_envelope(self.nominal, self.options, self._normal, self._environment,
                                      scenario.reference, np.asarray(scenario.q0, float))
        ref, n, v = scenario.reference, self._normal, self.envelope.approach_speed
        if n is not None and np.isfinite(v):
            toward = float(np.max(-np.asarray(ref.v)[:, :3] @ n))
            if toward > v:
                raise ParameterError("approach_speed", f"the task's reference moves the tool "
                                     f"towards the surface at {toward:.3g} m/s, over the "
                                     f"bound {v:.3g} m/s that keeps the impact under the "
                                     "collision thresholds; slow the approach or raise the "
                                     "thresholds")

    # ------------------------------------------------------------------ setup

    def connect(self) -> None:
        """Probe, connect, check the robot's mode, set its collision behaviour, choose gravity.

        Raises:
            ParameterError: ``realtime: enforce`` on a machine without
                real-time scheduling (before anything is sent).
            SimulationFault: ``connection_refused`` (no robot, FCI off),
                ``no_answer`` (no state within ``connect_timeout``),
                ``interrupted`` (SIGINT/SIGTERM while waiting) or
                ``robot_reflex`` (the robot is in a reflex or user-stop mode).
        """
        o = self.options
        if o.realtime == "enforce":
            ok, why = realtime_capable()
            if not ok:
                raise ParameterError("realtime", f"enforce needs real-time scheduling and "
                                     f"{why}; use realtime: ignore on this machine")
        pf = self._pf = import_pylibfranka() if self._driver is None else self._driver
        self._errors = libfranka_errors(pf)
        _log.info("connecting to the robot at %s (at most %g s)", o.host, o.connect_timeout)
        probe = getattr(self._driver, "probe", None) or connection.probe
        answer = probe(o.host, o.connect_timeout, self._check_signal)
        if answer.mode not in ("Idle", "Move"):
            raise SimulationFault("robot_reflex", 0.0, f"the robot at {o.host} is in mode "
                                  f"{answer.mode}; clear it (Desk, or "
                                  "Robot.automatic_error_recovery) before a run",
                                  {"robot_mode": answer.mode})
        cfg = pf.RealtimeConfig.kEnforce if o.realtime == "enforce" else \
            pf.RealtimeConfig.kIgnore
        try:
            self.robot = pf.Robot(o.host, cfg)
        except pf.RealtimeException as exc:
            raise ParameterError("realtime", f"libfranka: {exc}") from None
        except pf.NetworkException as exc:
            raise SimulationFault("connection_refused", 0.0, f"cannot connect to the robot "
                                  f"at {o.host}: {exc}", {"host": o.host}) from None
        except self._errors as exc:
            raise SimulationFault("robot_error", 0.0, f"the robot at {o.host} refused the "
                                  f"connection: {exc}", {"host": o.host}) from None
        state = self.robot.read_once()
        mode = state.robot_mode
        if mode not in (pf.RobotMode.Idle, pf.RobotMode.Move):
            self.robot = None
            raise SimulationFault("robot_reflex", 0.0, f"the robot at {o.host} is in mode "
                                  f"{mode.name} (errors: {state.current_errors}); clear it "
                                  "(Desk, or Robot.automatic_error_recovery) before a run",
                                  {"robot_mode": mode.name})
        e = self.envelope
        self.robot.set_collision_behavior(list(e.lower_torque), list(e.upper_torque),
                                          list(e.lower_force), list(e.upper_force))
        self.model = self.robot.load_model()
        self._state = state
        self.gravity_source = self._choose_gravity(state)

    def _choose_gravity(self, state) -> str:
        """``auto``: libfranka's model unless it returns zeros where the nominal one does not."""
        if self.options.gravity != "auto":
            return self.options.gravity
        g = np.asarray(self.model.gravity(state), float)
        m = self.nominal
        g_nom = pin.computeGeneralizedGravity(m.model, m.data, np.asarray(state.q, float))
        if np.all(np.abs(g) < 1e-9) and np.max(np.abs(g_nom)) > 1e-6:
            _log.warning("libfranka's Model.gravity returns zeros at q = %s (a simulator, e.g. "
                         "franky-sim): the plant takes the nominal model's g(q) out of the "
                         "command instead", np.round(np.asarray(state.q), 3).tolist())
            return "nominal"
        return "libfranka"

    # ---------------------------------------------------------------- protocol

    def reset(self, q0: np.ndarray, dq0: np.ndarray) -> None:
        """Connect, start control and move the arm slowly to q0 (7,) rad; hold, tare.

        The approach is a quintic joint trajectory (zero velocity and
        acceleration at both ends, peak joint speed ``move_speed``) tracked by
        a joint PD through the torque interface (in shadow mode: sent as
        joint positions to libfranka's joint impedance), then ``tare_time``
        of holding still, over which the observer's mean residual is taken as
        its zero. ``dq0`` must be zero (a real arm starts at rest). SIGINT
        and SIGTERM are caught from here to :meth:`close`.

        Raises:
            ParameterError: dq0 is not zero, or ``realtime: enforce`` without
                real-time scheduling.
            SimulationFault: as :meth:`connect`, or a fault during the move.
        """
        if np.any(np.asarray(dq0, float) != 0):
            raise ParameterError("dq0", "a real arm starts at rest: dq0 must be zero")
        q0 = np.asarray(q0, float)
        if self._ctl is not None:  # a second run on this plant: end the first one's control
            self._finish()
            self._restore()
        self._closed = False
        self._signal = None
        self._rec = CycleRecord(self._rec.capacity, self.options.deadline)
        if np.any(q0 < self._q_lo) or np.any(q0 > self._q_hi):
            i = int(np.argmax((q0 < self._q_lo) | (q0 > self._q_hi)))
            raise SimulationFault("position_limit", 0.0, f"the start posture puts "
                                  f"{self.joint_names[i]} at {q0[i]:.4f} rad, outside "
                                  f"[{self._q_lo[i]:.4f}, {self._q_hi[i]:.4f}]; change "
                                  "task.start or task.seed_posture")
        self._install_signals()
        try:
            if self.robot is None:
                self.connect()
            self._start(q0)
        except BaseException:
            self.close()
            raise

    def _start(self, q0: np.ndarray) -> None:
        o, pf = self.options, self._pf
        qs = np.asarray(self._state.q, float)
        if np.any(qs < self._q_lo) or np.any(qs > self._q_hi):
            i = int(np.argmax((qs < self._q_lo) | (qs > self._q_hi)))
            raise SimulationFault("position_limit", 0.0, f"the arm stands with "
                                  f"{self.joint_names[i]} at {qs[i]:.4f} rad, outside "
                                  f"[{self._q_lo[i]:.4f}, {self._q_hi[i]:.4f}] before the "
                                  f"run; {_RESTART}", {"joint": self.joint_names[i]})
        self._freeze_gc()
        try:
            self._ctl = self.robot.start_joint_position_control(
                pf.ControllerMode.JointImpedance) if self.shadow else \
                self.robot.start_torque_control()
        except self._errors as exc:
            raise SimulationFault("robot_reflex", 0.0, f"the robot refused the motion: {exc}") \
                from None
        self._need_read = True
        state = self._read(0.0)
        qs = np.array(state.q)
        dist = float(np.max(np.abs(q0 - qs)))
        T = max(1.0, 15.0 / 8.0 * dist / o.move_speed)  # quintic peak speed 15/8 Δ/T
        kp, kd = self._kp, self._kd
        n_move, n_hold = int(np.ceil(T * 1000)), int(round(o.tare_time * 1000))
        q = qs
        dq = np.array(state.dq)
        cy = self.cycle = self._make_cycle()
        if cy is None:
            self.observer.reset(q, dq)
        else:
            cy.reset(q, dq)
        self.shaper.reset(np.zeros(7))
        _log.info("moving to the start posture: %.2f s (max %.3f rad)", T, dist)
        r_sum, r_n = np.zeros(7), 0
        for k in range(n_move + n_hold):
            s = min(k / n_move, 1.0) if n_move else 1.0
            b = s ** 3 * (10 - 15 * s + 6 * s * s)
            db = 30 * s * s * (1 - s) ** 2 / T
            dd = 60 * s * (1 - s) * (1 - 2 * s) / T ** 2
            q_d = qs + b * (q0 - qs)
            if self.shadow:
                self._write_hold(q_d, float(k) * 1e-3)
            else:
                dq_d, ddq_d = db * (q0 - qs), dd * (q0 - qs)
                M = self.nominal.mass_matrix(q)
                tau = kp * (q_d - q) + kd * (dq_d - dq) + M @ ddq_d  # the robot adds gravity
                self._write(self.shaper(tau), q, dq, float(k) * 1e-3)
            state = self._read(float(k) * 1e-3)
            q, dq = np.array(state.q), np.array(state.dq)
            tau_J = np.asarray(state.tau_J, float)
            r = self.observer.update(q, dq, tau_J) if cy is None else cy.observe(q, dq, tau_J)
            if k >= n_move + n_hold // 2:
                r_sum += r
                r_n += 1
        self.move_time = T
        self.start_error = float(np.max(np.abs(q - q0)))
        r_tare = r_sum / r_n if r_n else np.zeros(7)
        J = self.nominal.tool_jacobian(q)
        self._tare = -self.observer.wrench_on_tool(J, r_tare)  # w_e of the tare
        self._tare_r = r_tare
        if cy is not None:
            cy.tare(r_tare)
        # the run starts at the next readOnce (in sense()): one tick after this write
        self._hold = q0.copy()
        if self.shadow:
            self._write_hold(q0, 0.0)
        else:
            self._write(self.shaper(kp * (q0 - q) - kd * dq), q, dq, 0.0)
        self._t_prev_read = 0
        self._t0 = state.time.to_sec() + 1e-3
        self._k = 0
        self._missed_run = 0
        self._touched = False  # the approach bound holds until the first contact
        _log.info("run started%s: at the start posture after a %.2f s move (max error %.2g "
                  "rad), observer tared", " (shadow: no torque sent)" if self.shadow else "",
                  T, self.start_error)

    def sense(self) -> Measurement:
        """Block on readOnce; the arm's (q, q̇) and the estimated wrench of the tool on the table.

        Also checks the envelope: the contact-force ceiling, the approach speed
        before contact and the workspace box (a fault stops the arm).
        """
        t = float(self._k) * 1e-3
        state = self._read(t)
        if self.cycle is not None:
            return self._sense_compiled(self.cycle, state, t)
        now = self._t_state
        q, dq = np.array(state.q), np.array(state.dq)
        self._tau_J[:] = state.tau_J
        o = self.options
        m = self.nominal
        if o.wrench == "robot":
            p_K = (pose_matrix(state.O_T_EE) @ pose_matrix(state.EE_T_K))[:3, 3]
            # Franka's: the wrench on the robot, about K; ours: of the tool on the table
            w = -wrench_at_tool(np.asarray(state.O_F_ext_hat_K, float), p_K,
                                m.tool_pose(q).translation)
            r = np.full(7, np.nan)
        else:
            r = self.observer.update(q, dq, self._tau_J) - self._tare_r
            J = m.tool_jacobian(q)
            w = -self.observer.wrench_on_tool(J, r)
        self._g = self._gravity(q, state)
        f_n = float(w[:3] @ -self._normal) if self._normal is not None else \
            float(np.linalg.norm(w[:3]))
        f_c = float(np.linalg.norm(w[:3])) if f_n > o.contact_threshold else 0.0
        period = (now - self._t_prev_read) * 1e-9 if self._t_prev_read else np.nan
        self._t_prev_read = now
        self._rec.sensed(self._k, state, q, dq, w, f_n, period, self._state_period)
        self._state = state
        self._check_envelope(t, q, dq, f_n)
        self._t_read = time.perf_counter_ns()
        self._rec.sense_time[self._k] = (self._t_read - now) * 1e-9 \
            if self._k < self._rec.capacity else 0.0
        self._wrench = w
        return Measurement(q, dq, w, r, f_c, np.nan, _NO_STATE)

    def _sense_compiled(self, cy: CompiledCycle, state, t: float) -> Measurement:
        """:meth:`sense` after readOnce through the compiled cycle (the same equations)."""
        now = self._t_state
        q, dq = np.array(state.q), np.array(state.dq)
        tau_J = self._tau_J
        tau_J[:] = state.tau_J
        code = cy.sense(q, dq, tau_J)
        w, r = cy.w.copy(), cy.r.copy()
        f_n = cy.f_n
        self._g = cy.g if self.gravity_source == "nominal" else self._gravity(q, state)
        period = (now - self._t_prev_read) * 1e-9 if self._t_prev_read else np.nan
        self._t_prev_read = now
        self._rec.sensed(self._k, state, q, dq, w, f_n, period, self._state_period)
        self._state = state
        self._q, self._dq = q, dq
        if code:  # the envelope: the Python check names what was crossed and stops the arm
            self._touched = cy.touched
            self._check_envelope(t, q, dq, f_n)
        self._t_read = time.perf_counter_ns()
        self._rec.sense_time[self._k] = (self._t_read - now) * 1e-9 \
            if self._k < self._rec.capacity else 0.0
        self._wrench = w
        return Measurement(q, dq, w, r, cy.f_c, np.nan, _NO_STATE)

    def _make_cycle(self) -> CompiledCycle | None:
        """The run's compiled cycle from the options and the envelope, or None (Python path)."""
        o, e = self.options, self.envelope
        if o.cycle != "compiled" or o.wrench != "observer" or self.shadow:
            return None
        has_normal = self._normal is not None
        sense = {"normal": self._normal if has_normal else np.zeros(3),
                 "has_normal": float(has_normal), "box_min": e.box_min, "box_max": e.box_max,
                 "contact_threshold": o.contact_threshold,
                 "max_contact_force": e.max_contact_force,
                 "approach_speed": e.approach_speed, "rcond": 1e-6}
        sh = self.shaper
        command = {"tau_max": self._tau_max, "dq_max": self._dq_max, "q_lo": self._q_lo,
                   "q_hi": self._q_hi, "rate_max": sh.rate_max, "kp": self._kp, "kd": self._kd,
                   "rate_limit": float(sh.rate_limit),
                   "cutoff": 0.0 if sh.cutoff is None else sh.cutoff, "handover": sh.handover}
        self._last = np.zeros(7)
        return CompiledCycle(self.nominal, o.observer_gain, sense, command)

    def _check_envelope(self, t: float, q: np.ndarray, dq: np.ndarray, f_n: float) -> None:
        e = self.envelope
        if f_n > e.max_contact_force:
            self._fault("contact_force", t, f"the estimated contact force is {f_n:.1f} N, over "
                        f"the ceiling {e.max_contact_force:.1f} N (plant.franka."
                        "max_contact_force)", {"f_n": f_n})
        need_p = np.isfinite(e.box_min).any() or np.isfinite(e.box_max).any()
        if not (need_p or np.isfinite(e.approach_speed)):
            return
        p = self.nominal.tool_pose(q).translation
        out = (p < np.asarray(e.box_min)) | (p > np.asarray(e.box_max))
        if out.any():
            i = int(np.argmax(out))
            self._fault("workspace", t, f"the tool is at {'xyz'[i]} = {p[i]:.3f} m, outside the "
                        f"workspace box [{e.box_min[i]:.3f}, {e.box_max[i]:.3f}] m "
                        "(plant.franka.workspace_min/max)", {"p": p.tolist()})
        if f_n > self.options.contact_threshold:
            self._touched = True
        if self._normal is not None and np.isfinite(e.approach_speed) and not self._touched:
            v = float(-(self.nominal.tool_jacobian(q)[:3] @ dq) @ self._normal)
            if v > e.approach_speed:
                self._fault("approach_speed", t, f"the tool moves towards the surface at "
                            f"{v:.3f} m/s before contact, over {e.approach_speed:.3f} m/s "
                            "(the impact would pass the collision thresholds; "
                            "plant.franka.approach_speed)", {"v": v})

    def advance(self, tau: np.ndarray, dt: float) -> PlantStep:
        """Shape τ − g(q) (blend, filter, rate limit), check the limits and send it; watchdog.

        In shadow mode the shaped command is recorded, not sent: the hold's
        joint positions go to the robot instead.
        """
        t_adv = time.perf_counter_ns()
        k = self._k
        t = k * 1e-3
        if self.cycle is not None:
            return self._advance_compiled(self.cycle, tau, k, t, t_adv)
        state = self._state
        q, dq = np.asarray(state.q), np.asarray(state.dq)
        tau = np.asarray(tau, float)
        cmd = tau - self._g
        hold = self._kp * (self._hold - q) - self._kd * dq
        sent = self.shaper(cmd, hold, t)
        self._rec.command(k, (t_adv - self._t_read) * 1e-9, tau, cmd, sent,
                          self.shaper.limited)
        self._k = k + 1
        self._watch_deadline(t)
        if self.shadow:
            if k < self._rec.capacity:
                self._rec.over[k] = bool(np.any(np.abs(sent) > self._tau_max))
            bad = self._limit(np.zeros(7), q, dq, t)
            if bad is not None:
                self._fault(*bad)
            self._write_hold(self._hold, t)
        else:
            self._write(sent, q, dq, t)
            if k < self._rec.capacity:
                self._rec.written[k] = True
        if k < self._rec.capacity:
            self._rec.advance_time[k] = (self._t_write - t_adv) * 1e-9
        return PlantStep(_NAN7, _NAN7)

    def _watch_deadline(self, t: float) -> None:
        """Count consecutive cycles over the deadline (robot clock); a fault after max_missed."""
        missed = self._state_period > self.options.deadline + 1e-9
        self._missed_run = self._missed_run + 1 if missed else 0
        if self._missed_run >= self.options.max_missed:
            self._fault("deadline_missed", t, f"{self._missed_run} consecutive control cycles "
                        f"missed the {self.options.deadline * 1e3:g} ms deadline (last period "
                        f"{self._state_period * 1e3:.2f} ms on the robot's clock); is the "
                        "machine loaded, or not real-time?")

    def _advance_compiled(self, cy: CompiledCycle, tau: np.ndarray, k: int, t: float,
                          t_adv: int) -> PlantStep:
        """:meth:`advance` through the compiled cycle (torque mode: the same equations)."""
        sh = self.shaper
        q, dq = self._q, self._dq
        last = sh.last
        if last is not self._last:  # the kernel updates it in place
            self._last[:] = last
            sh.last = self._last
        code = cy.command(np.asarray(tau, float), self._g, q, dq, self._hold, t, self._last)
        sent = cy.sent
        sh.limited = cy.limited
        self._rec.command(k, (t_adv - self._t_read) * 1e-9, tau, cy.cmd, sent, sh.limited)
        self._k = k + 1
        self._watch_deadline(t)
        if code:  # a limit: the Python check names it; the command is not sent
            self._fault(*self._limit(sent, q, dq, t))
        cmd = self._pf.Torques(sent.tolist())
        cmd.motion_finished = False
        self._send(cmd, t)
        if k < self._rec.capacity:
            self._rec.written[k] = True
            self._rec.advance_time[k] = (self._t_write - t_adv) * 1e-9
        return PlantStep(_NAN7, _NAN7)

    # ------------------------------------------------------------ the record

    def record(self) -> dict[str, np.ndarray]:
        """The per-cycle record of the run so far (also after a fault).

        Returns:
            Arrays over the K samples reached: ``t`` (K,) robot time since the
            run's start, s; ``period`` (K,) wall time between readOnce returns,
            s (NaN on the first); ``robot_period`` (K,) libfranka's readOnce
            period, s; ``compute`` (K,) the controller's time between
            sense() returning and advance() being called, s (NaN where not
            reached); ``missed`` (K,) bool, ``robot_period`` over the
            deadline; ``success_rate`` (K,) the robot's
            ``control_command_success_rate``; ``q``, ``dq``, ``tau_J`` (K, 7);
            ``tau`` (K, 7) the controller's torque, ``tau_cmd`` (K, 7) the
            command it asks for, τ − g, ``tau_sent`` (K, 7) that command after
            the blend, filter and rate limit, N·m (in shadow mode: what would
            have been sent); ``rate_limited`` (K,) bool, the rate limit changed
            the command; ``written`` (K,) bool, whether it was sent (False on
            a command a limit refused, and always in shadow mode); ``over``
            (K,) bool, shadow mode only: the command would have crossed the
            torque limit; ``wrench`` (K, 6) the wrench estimate; ``f_n`` (K,)
            its normal component, N.
        """
        return self._rec.arrays(self._k)

    def timing(self) -> dict[str, float]:
        """Summary of :meth:`record`: compute and period percentiles (ms), misses, success rate.

        Also ``rate_limited_samples`` (the rate limit acted), ``shadow`` (1 in shadow
        mode) and ``shadow_over_limit`` (commands that would have crossed a torque limit).
        """
        rec = self.record()
        out: dict[str, float] = {"samples": float(len(rec["t"]))}
        for name in ("compute", "sense_time", "period"):
            v = rec[name][np.isfinite(rec[name])] * 1e3
            for p in (50, 99, 99.9):
                out[f"{name}_p{p:g}_ms"] = float(np.percentile(v, p)) if len(v) else np.nan
            out[f"{name}_max_ms"] = float(v.max()) if len(v) else np.nan
        out["deadline_misses"] = float(rec["missed"].sum())
        sr = rec["success_rate"]
        out["success_rate_min"] = float(sr.min()) if len(sr) else np.nan
        out["success_rate_mean"] = float(sr.mean()) if len(sr) else np.nan
        out["rate_limited_samples"] = float(rec["rate_limited"].sum())
        out["shadow"] = float(self.shadow)
        out["shadow_over_limit"] = float(rec["over"].sum())
        return out

    # ------------------------------------------------------------- stopping

    def close(self) -> None:
        """End the motion (the arm stopped, ``motion_finished``); restore the collector, signals.

        Drops the connection: a robot (and franky-sim) takes one client at a time.
        """
        if self._closed:
            return
        self._closed = True
        try:
            self._finish()
        finally:
            self._restore()
            self._ctl = self.model = self.robot = None

    def _finish(self) -> None:
        """Stop the arm: ramp the command to joint damping under the rate limit, then finish.

        The ramp (at most 100 ms: libfranka's rate limit from the last command
        to −K_d q̇) avoids a torque step at the stop; if the link is gone the
        robot is asked to stop (best effort; its communication reflex stops
        it anyway).
        """
        ctl, pf = self._ctl, self._pf
        if ctl is None:
            return
        self._ctl = None
        try:
            if self._need_read:
                state, _ = ctl.readOnce()
            else:
                state = self._state
            if self.shadow:
                cmd = pf.JointPositions(list(map(float, self._hold)))
                cmd.motion_finished = True
                ctl.writeOnce(cmd)
                return
            for _ in range(100):
                target = -self._kd * np.asarray(state.dq)
                sent = self.shaper(target)
                if not self.shaper.limited:
                    break
                tau = pf.Torques(sent.tolist())
                tau.motion_finished = False
                ctl.writeOnce(tau)
                state, _ = ctl.readOnce()
            tau = pf.Torques(self.shaper.last.tolist())
            tau.motion_finished = True
            ctl.writeOnce(tau)
        except Exception:  # the link is gone: the robot's own communication reflex stops it
            try:
                self.robot.stop()
            except Exception:
                pass

    def _fault(self, kind: str, t: float, message: str, values: dict | None = None):
        """Stop the arm and raise the fault (the record is kept)."""
        try:
            self.close()
        finally:
            vals = dict(values or {}, samples=self._k)
            raise SimulationFault(kind, t, f"{message}; the arm was sent a stop, "
                                  f"{self._k} samples kept", vals)

    # ------------------------------------------------------------- internals

    def _check_signal(self) -> None:
        """The fault of a SIGINT/SIGTERM received since reset() (no-op without one)."""
        if self._signal is not None:
            name = signal.Signals(self._signal).name
            raise SimulationFault("interrupted", float(self._k) * 1e-3, f"{name} received"
                                  + (" (Ctrl-C)" if self._signal == signal.SIGINT else "")
                                  + " while connecting to the robot", {"signal": name})

    def _read(self, t: float):
        """readOnce, with every way it can fail turned into a fault."""
        pf = self._pf
        if self._signal is not None:
            name = signal.Signals(self._signal).name
            self._fault("interrupted", t, f"{name} received"
                        + (" (Ctrl-C)" if self._signal == signal.SIGINT else ""),
                        {"signal": name})
        try:
            state, period = self._ctl.readOnce()
            self._t_state = time.perf_counter_ns()
        except pf.NetworkException as exc:
            self._fault("connection_lost", t, f"the connection to the robot at "
                        f"{self.options.host} was lost: {exc}")
        except pf.ControlException as exc:
            self._fault("robot_reflex", t, f"the robot stopped the motion (reflex): {exc}")
        except self._errors as exc:
            self._fault("robot_error", t, f"libfranka: {exc}")
        self._need_read = False
        self._state_period = period.to_sec()
        if state.robot_mode != pf.RobotMode.Move:
            self._fault("robot_reflex", t, f"the robot left Move mode: {state.robot_mode.name}"
                        f" (errors: {state.last_motion_errors})",
                        {"robot_mode": state.robot_mode.name})
        return state

    def _write(self, sent: np.ndarray, q: np.ndarray, dq: np.ndarray, t: float) -> None:
        """The limits, then writeOnce of a torque."""
        bad = self._limit(sent, q, dq, t)
        if bad is not None:
            self._fault(*bad)
        cmd = self._pf.Torques(sent.tolist())
        cmd.motion_finished = False
        self._send(cmd, t)

    def _write_hold(self, q_d: np.ndarray, t: float) -> None:
        """Send joint positions (shadow mode: libfranka's joint impedance holds q_d)."""
        cmd = self._pf.JointPositions(list(map(float, q_d)))
        cmd.motion_finished = False
        self._send(cmd, t)

    def _send(self, cmd, t: float) -> None:
        self._t_write = time.perf_counter_ns()
        try:
            self._ctl.writeOnce(cmd)
        except self._pf.NetworkException as exc:
            self._fault("connection_lost", t, f"the connection to the robot at "
                        f"{self.options.host} was lost: {exc}")
        except self._errors as exc:
            self._fault("robot_error", t, f"libfranka refused the command: {exc}")
        self._need_read = True

    def _limit(self, sent, q, dq, t):
        """(kind, t, message, values) of the first limit crossed, or None."""
        names = self.joint_names
        if not (np.all(np.isfinite(sent)) and np.all(np.isfinite(q))
                and np.all(np.isfinite(dq))):
            return "non_finite", t, "a non-finite torque command or state", {}
        over = np.abs(sent) > self._tau_max
        if over.any():
            i = int(np.argmax(over))
            return ("torque_limit", t, f"the command on {names[i]} is {sent[i]:.2f} N·m, over "
                    f"its limit {self._tau_max[i]:.2f} N·m (not sent)",
                    {"joint": names[i], "tau": float(sent[i])})
        over = np.abs(dq) > self._dq_max
        if over.any():
            i = int(np.argmax(over))
            return ("velocity_limit", t, f"{names[i]} moves at {dq[i]:.3f} rad/s, over "
                    f"{self._dq_max[i]:.3f} rad/s", {"joint": names[i], "dq": float(dq[i])})
        over = (q < self._q_lo) | (q > self._q_hi)
        if over.any():
            i = int(np.argmax(over))
            return ("position_limit", t, f"{names[i]} is at {q[i]:.4f} rad, outside "
                    f"[{self._q_lo[i]:.4f}, {self._q_hi[i]:.4f}]",
                    {"joint": names[i], "q": float(q[i])})
        return None

    def _gravity(self, q: np.ndarray, state) -> np.ndarray:
        if self.gravity_source == "libfranka":
            return np.asarray(self.model.gravity(state), float)
        m = self.nominal
        return pin.computeGeneralizedGravity(m.model, m.data, q).copy()

    def _install_signals(self) -> None:
        """SIGINT and SIGTERM end the run at the next cycle (main thread only)."""
        import threading

        if threading.current_thread() is not threading.main_thread() or self._old_handlers:
            return

        def handler(signum, frame):
            self._signal = signum

        for s in (signal.SIGINT, signal.SIGTERM):
            self._old_handlers[s] = signal.signal(s, handler)
        atexit.register(self.close)

    def _freeze_gc(self) -> None:
        if not self.options.freeze_gc or self._gc_was_enabled is not None:
            return
        self._gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()

    def _restore(self) -> None:
        for s, h in self._old_handlers.items():
            signal.signal(s, h)
        self._old_handlers = {}
        if self._gc_was_enabled is not None:
            gc.unfreeze()
            if self._gc_was_enabled:
                gc.enable()
            self._gc_was_enabled = None
        try:
            atexit.unregister(self.close)
        except Exception:
            pass
