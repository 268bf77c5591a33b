"""A real arm behind the plant protocol: a Franka FR3 through libfranka (pylibfranka).

The controller keeps its own Pinocchio estimate of the FR3; this plant is the
robot. Per control sample the loop calls :meth:`FrankaPlant.sense`, which
blocks on libfranka's ``readOnce`` (the robot owns the 1 kHz clock), then the
controller, then :meth:`FrankaPlant.advance`, which checks the command against
Franka's limits and sends it with ``writeOnce``.

Gravity: the FR3's torque interface adds the robot's own gravity model to
the command, so the plant sends τ − g(q). ``gravity: nominal`` (default) takes
g from the NOMINAL Pinocchio FR3 model (the URDF the plant was built with);
``gravity: libfranka`` from libfranka's ``Model.gravity(state)``, the very
model the robot adds (on franky-sim that call returns zeros: measured, so it
is not the default). The controller's own gravity estimate ĝ stays in τ, so
the arm holds still under the controller when ĝ is right.

The wrench: an FR3 has no wrist force sensor. ``wrench: observer`` runs the
generalized-momentum observer (De Luca & Mattone 2003;
:class:`~hybrid_impedance.robot.momentum.MomentumObserver`)
on q, q̇ and the measured joint torque ``tau_J`` with the nominal model, tares
it while the arm holds still at the start posture, and maps its residual to
the tool through the tool Jacobian. ``wrench: robot`` returns Franka's own
``O_F_ext_hat_K`` (zero on franky-sim).

Faults (a lost or refused connection, a reflex, a crossed limit, SIGINT or
SIGTERM, the watchdog) stop the arm (zero torque with ``motion_finished``) and
raise :class:`~hybrid_impedance.errors.SimulationFault` (exit code 3) naming
what happened; the samples so far stay in :meth:`FrankaPlant.record`.

The plant must be closed after the run (:meth:`FrankaPlant.close`; the loop
does not know about it): :func:`run_case` does it.
"""

from __future__ import annotations

import atexit
import gc
import logging
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import HybridImpedanceError, ParameterError, SimulationFault, URDFError
from ..robot.model import RobotModel
from ..robot.momentum import MomentumObserver
from .base import Measurement, Plant, PlantStep
from .environments import Environment
from .franka_options import FR3_DQ_MAX, FR3_Q_MAX, FR3_Q_MIN, FR3_TAU_MAX, FrankaOptions

__all__ = ["FrankaOptions", "FrankaPlant", "realtime_capable", "resolve_urdf"]

_log = logging.getLogger(__name__)
SCHEME = "franky-sim://"
_MISSING = ("pylibfranka is not installed: pip install 'hybrid-impedance[franka]' "
            "(or pip install pylibfranka)")
_NAN7 = np.full(7, np.nan)
_NAN7.flags.writeable = False
_NO_STATE = np.zeros(0)
_NO_STATE.flags.writeable = False


def resolve_urdf(uri: str | os.PathLike) -> Path:
    """The file a ``franky-sim://<file>`` URI names in the installed franky-sim package.

    ``franky-sim://fr3.urdf`` is ``franky_sim/assets/fr3.urdf`` (Franka's FR3
    description with its hand, Apache-2.0); anything else is returned as a path.

    Raises:
        URDFError: franky-sim is not installed, or has no such file (one line).
    """
    s = str(uri)
    if not s.startswith(SCHEME):
        return Path(s)
    rest = s[len(SCHEME):].removeprefix("assets/")
    try:
        import franky_sim
    except ImportError:
        raise URDFError(f"{s}: franky-sim is not installed (pip install "
                        "'hybrid-impedance[franka]')") from None
    path = Path(franky_sim.__file__).parent / "assets" / rest
    if not path.is_file():
        raise URDFError(f"{s}: franky-sim {getattr(franky_sim, '__version__', '')} has no "
                        f"assets/{rest}")
    return path


def realtime_capable() -> tuple[bool, str]:
    """Whether this process can run libfranka's kEnforce: a PREEMPT_RT kernel and SCHED_FIFO rights.

    Returns:
        (capable, the reason when not).
    """
    rt = Path("/sys/kernel/realtime")
    kernel_rt = (rt.is_file() and rt.read_text().strip() == "1") or \
        "PREEMPT_RT" in os.uname().version
    if not kernel_rt:
        return False, f"the kernel is not PREEMPT_RT ({os.uname().release}, " \
                      f"{os.uname().version.strip()})"
    try:
        import resource
        rtprio = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    except (ImportError, OSError):
        rtprio = 0
    if os.geteuid() != 0 and rtprio == 0:
        return False, "no real-time priority allowed (RLIMIT_RTPRIO = 0: add the user to " \
                      "a group with rtprio 99 in /etc/security/limits.conf)"
    return True, ""


def _import_pylibfranka():
    try:
        import pylibfranka
    except ImportError:
        raise HybridImpedanceError(_MISSING) from None
    return pylibfranka


def _libfranka_errors(pf) -> tuple[type[BaseException], ...]:
    """Every exception pylibfranka raises (its classes do not share a base but RuntimeError)."""
    return tuple(getattr(pf, n) for n in ("FrankaException", "CommandException",
                                           "ControlException", "InvalidOperationException",
                                           "NetworkException", "RealtimeException")
                 if hasattr(pf, n))


class FrankaPlant(Plant):
    """A Franka FR3 (or franky-sim) through libfranka's torque interface, at 1 kHz.

    Args:
        robot: the NOMINAL FR3 model (7 joints, the fingers locked); the
            plant keeps its own copy (its own ``pin.Data``) for gravity and the
            observer.
        environment: the experiment's surface, used only for its normal (the
            normal force that ``Measurement.f_contact`` reports); None: the
            force's magnitude.
        options: the robot's address, real-time mode, wrench source, limits.
        control_period: s; must be Franka's 1 ms.
        capacity: control samples the per-cycle record can hold.

    Raises:
        ParameterError: on ``control_period`` (not 1 ms) or ``robot`` (not 7 joints).
    """

    def __init__(self, robot: RobotModel, environment: Environment | None = None,
                 options: FrankaOptions | None = None, control_period: float = 1e-3,
                 capacity: int = 120_000):
        if abs(control_period - 1e-3) > 1e-9:
            raise ParameterError("control_period", f"Franka's torque interface runs at "
                                 f"1 kHz (0.001 s), got {control_period:g} s")
        if robot.n != 7:
            raise ParameterError("robot", f"an FR3 has 7 joints, the model has {robot.n}")
        self.options = options or FrankaOptions()
        self.nominal = RobotModel(robot.model, robot.tool_frame, source=robot.source)
        self.n = 7
        self.joint_names = tuple(robot.joint_names)
        self.n_env_states = 0
        normal = getattr(environment, "normal", None)
        self._normal = None if normal is None else np.asarray(normal, float)
        self.observer = MomentumObserver(self.nominal, self.options.observer_gain, 1e-3)
        o = self.options
        self._tau_max = np.asarray(FR3_TAU_MAX) * o.tau_margin
        self._dq_max = np.asarray(FR3_DQ_MAX) * o.dq_max_scale
        self._q_lo = np.asarray(FR3_Q_MIN) + o.q_margin
        self._q_hi = np.asarray(FR3_Q_MAX) - o.q_margin
        self.robot: Any = None       # pylibfranka.Robot once connected
        self.model: Any = None       # libfranka's Model
        self._ctl: Any = None        # the active torque control
        self._pf: Any = None
        self._errors: tuple[type[BaseException], ...] = ()
        self._state: Any = None      # the last RobotState read
        self._need_read = True       # the next libfranka call must be a readOnce
        self._tare = np.zeros(6)
        self._tare_r = np.zeros(7)
        self._state_period = 1e-3   # libfranka's last readOnce period, s
        self._g = np.zeros(7)
        self._tau_J = np.zeros(7)
        self._wrench = np.zeros(6)
        self._t0 = 0.0               # robot time at the run's first sample, s
        self._t_read = 0             # perf_counter_ns when sense() returned
        self._t_prev_read = 0
        self._missed_run = 0
        self._signal: int | None = None
        self._old_handlers: dict[int, Any] = {}
        self._gc_was_enabled: bool | None = None
        self._closed = False
        self._k = 0
        self._rec = _Record(capacity, self.options.deadline)
        self.move_time = 0.0         # s the approach move took
        self.start_error = np.nan    # rad, max |q − q0| when the run started
        self._stop_message = ""

    # ------------------------------------------------------------------ setup

    def connect(self) -> None:
        """Connect, check the robot's mode, set its collision behaviour.

        Raises:
            ParameterError: ``realtime: enforce`` on a machine without
                real-time scheduling (before anything is sent).
            SimulationFault: ``connection_refused`` (no robot, FCI off) or
                ``robot_reflex`` (the robot is in a reflex or user-stop mode).
        """
        o = self.options
        if o.realtime == "enforce":
            ok, why = realtime_capable()
            if not ok:
                raise ParameterError("realtime", f"enforce needs real-time scheduling and "
                                     f"{why}; use realtime: ignore on this machine")
        pf = self._pf = _import_pylibfranka()
        self._errors = _libfranka_errors(pf)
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
        self.robot.set_collision_behavior(list(o.lower_torque_thresholds),
                                          list(o.upper_torque_thresholds),
                                          list(o.lower_force_thresholds),
                                          list(o.upper_force_thresholds))
        self.model = self.robot.load_model()
        self._state = state

    # ---------------------------------------------------------------- protocol

    def reset(self, q0: np.ndarray, dq0: np.ndarray) -> None:
        """Connect, start torque control and move the arm slowly to q0 (7,) rad; hold, tare.

        The approach is a quintic joint trajectory (zero velocity and
        acceleration at both ends, peak joint speed ``move_speed``) tracked by
        a joint PD through the same torque interface, then ``tare_time`` of
        holding still, over which the observer's mean residual is taken as its
        zero. ``dq0`` must be zero (a real arm starts at rest).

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
        self._rec = _Record(self._rec.capacity, self.options.deadline)
        if self.robot is None:
            self.connect()
        o = self.options
        if np.any(q0 < self._q_lo) or np.any(q0 > self._q_hi):
            i = int(np.argmax((q0 < self._q_lo) | (q0 > self._q_hi)))
            raise SimulationFault("position_limit", 0.0, f"the start posture puts "
                                  f"{self.joint_names[i]} at {q0[i]:.4f} rad, outside "
                                  f"[{self._q_lo[i]:.4f}, {self._q_hi[i]:.4f}]")
        self._install_signals()
        self._freeze_gc()
        try:
            self._ctl = self.robot.start_torque_control()
        except self._errors as exc:
            self._restore()
            raise SimulationFault("robot_reflex", 0.0, f"torque control refused: {exc}") \
                from None
        self._need_read = True
        state = self._read(0.0)
        qs = np.array(state.q)
        dist = float(np.max(np.abs(q0 - qs)))
        T = max(1.0, 15.0 / 8.0 * dist / o.move_speed)  # quintic peak speed 15/8 Δ/T
        kp, kd = np.asarray(o.move_kp), np.asarray(o.move_kd)
        n_move, n_hold = int(np.ceil(T * 1000)), int(round(o.tare_time * 1000))
        q = qs
        dq = np.array(state.dq)
        self.observer.reset(q, dq)
        r_sum, r_n = np.zeros(7), 0
        for k in range(n_move + n_hold):
            s = min(k / n_move, 1.0) if n_move else 1.0
            b = s ** 3 * (10 - 15 * s + 6 * s * s)
            db = 30 * s * s * (1 - s) ** 2 / T
            dd = 60 * s * (1 - s) * (1 - 2 * s) / T ** 2
            q_d = qs + b * (q0 - qs)
            dq_d, ddq_d = db * (q0 - qs), dd * (q0 - qs)
            M = self.nominal.mass_matrix(q)
            tau = kp * (q_d - q) + kd * (dq_d - dq) + M @ ddq_d  # the robot adds gravity
            self._write(tau, q, dq, float(k) * 1e-3, moving=True)
            state = self._read(float(k) * 1e-3)
            q, dq = np.array(state.q), np.array(state.dq)
            r = self.observer.update(q, dq, np.asarray(state.tau_J))
            if k >= n_move + n_hold // 2:
                r_sum += r
                r_n += 1
        self.move_time = T
        self.start_error = float(np.max(np.abs(q - q0)))
        r_tare = r_sum / r_n if r_n else np.zeros(7)
        J = self.nominal.tool_jacobian(q)
        self._tare = -self.observer.wrench_on_tool(J, r_tare)  # w_e of the tare
        self._tare_r = r_tare
        # the run starts at the next readOnce (in sense()): one tick after this write
        self._hold = q.copy()
        self._write(kp * (q0 - q) - kd * dq, q, dq, 0.0, moving=True)
        self._t_prev_read = 0
        self._t0 = state.time.to_sec() + 1e-3
        self._k = 0
        self._missed_run = 0
        _log.info("run started: at the start posture after a %.2f s move (max error %.2g rad), "
                  "observer tared", T, self.start_error)

    def sense(self) -> Measurement:
        """Block on readOnce; the arm's (q, q̇) and the estimated wrench of the tool on the table."""
        t = float(self._k) * 1e-3
        state = self._read(t)
        now = time.perf_counter_ns()
        q, dq = np.array(state.q), np.array(state.dq)
        self._tau_J[:] = state.tau_J
        o = self.options
        if o.wrench == "robot":
            w = -np.asarray(state.O_F_ext_hat_K, float)  # Franka's: force on the robot
            r = np.full(7, np.nan)
        else:
            r = self.observer.update(q, dq, self._tau_J) - self._tare_r
            J = self.nominal.tool_jacobian(q)
            w = -self.observer.wrench_on_tool(J, r)
        self._g = self._gravity(q, state)
        f_n = float(w[:3] @ -self._normal) if self._normal is not None else \
            float(np.linalg.norm(w[:3]))
        f_c = float(np.linalg.norm(w[:3])) if f_n > o.contact_threshold else 0.0
        period = (now - self._t_prev_read) * 1e-9 if self._t_prev_read else np.nan
        self._t_prev_read = now
        self._rec.sensed(self._k, state, q, dq, w, f_n, period, self._state_period)
        self._state = state
        self._t_read = time.perf_counter_ns()
        self._rec.sense_time[self._k] = (self._t_read - now) * 1e-9 \
            if self._k < self._rec.capacity else 0.0
        self._wrench = w
        return Measurement(q, dq, w, r, f_c, np.nan, _NO_STATE)

    def advance(self, tau: np.ndarray, dt: float) -> PlantStep:
        """Check τ (7,) N·m and the state against Franka's limits; send τ − g(q); watchdog."""
        t_adv = time.perf_counter_ns()
        k = self._k
        t = k * 1e-3
        state = self._state
        q, dq = np.asarray(state.q), np.asarray(state.dq)
        tau = np.asarray(tau, float)
        sent = tau - self._g
        self._rec.command(k, (t_adv - self._t_read) * 1e-9, tau, sent)
        self._k = k + 1
        missed = self._state_period > self.options.deadline + 1e-9
        self._missed_run = self._missed_run + 1 if missed else 0
        if self._missed_run >= self.options.max_missed:
            self._fault("deadline_missed", t, f"{self._missed_run} consecutive control cycles "
                        f"missed the {self.options.deadline * 1e3:g} ms deadline (last period "
                        f"{self._state_period * 1e3:.2f} ms on the robot's clock); is the "
                        "machine loaded, or not real-time?")
        self._write(sent, q, dq, t, moving=False)
        self._rec.written[k] = k < self._rec.capacity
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
            ``tau`` (K, 7) the controller's torque, ``tau_sent`` (K, 7) the
            command τ − g, N·m, and ``written`` (K,) bool, whether it was sent
            (False on a command a limit refused); ``wrench`` (K, 6) the wrench estimate;
            ``f_n`` (K,) its normal component, N.
        """
        return self._rec.arrays(self._k)

    def timing(self) -> dict[str, float]:
        """Summary of :meth:`record`: compute and period percentiles (ms), misses, success rate."""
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
        return out

    # ------------------------------------------------------------- stopping

    def close(self) -> None:
        """End torque control (zero torque, ``motion_finished``); restore the collector, signals."""
        if self._closed:
            return
        self._closed = True
        try:
            self._finish()
        finally:
            self._restore()
            # drop the connection: a robot (and franky-sim) takes one client at a time
            self._ctl = self.model = self.robot = None

    def _finish(self) -> None:
        """Send the stop; if the link is gone, ask the robot to stop (best effort)."""
        ctl, pf = self._ctl, self._pf
        if ctl is None:
            return
        self._ctl = None
        try:
            if self._need_read:
                ctl.readOnce()
            tau = pf.Torques([0.0] * 7)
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

    def _read(self, t: float):
        """readOnce, with every way it can fail turned into a fault."""
        pf = self._pf
        if self._signal is not None:
            name = signal.Signals(self._signal).name
            self._fault("interrupted", t, f"{name} received"
                        + (" (Ctrl-C)" if self._signal == signal.SIGINT else ""))
        try:
            state, period = self._ctl.readOnce()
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

    def _write(self, sent: np.ndarray, q: np.ndarray, dq: np.ndarray, t: float,
               moving: bool) -> None:
        """The limits, then writeOnce."""
        bad = self._limit(sent, q, dq, t)
        if bad is not None:
            self._fault(*bad)
        cmd = self._pf.Torques(sent.tolist())
        cmd.motion_finished = False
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
        if self.options.gravity == "libfranka":
            return np.asarray(self.model.gravity(state), float)
        m = self.nominal
        return pin.computeGeneralizedGravity(m.model, m.data, q).copy()

    def _install_signals(self) -> None:
        """SIGINT and SIGTERM end the run at the next cycle (main thread only)."""
        import threading

        if threading.current_thread() is not threading.main_thread():
            return

        def handler(signum, frame):
            self._signal = signum

        for s in (signal.SIGINT, signal.SIGTERM):
            self._old_handlers[s] = signal.signal(s, handler)
        atexit.register(self.close)

    def _freeze_gc(self) -> None:
        if not self.options.freeze_gc:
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


class _Record:
    """Preallocated per-cycle arrays (rows written in place: nothing the collector tracks)."""

    def __init__(self, capacity: int, deadline: float = 1.5e-3):
        self.capacity, self.deadline = capacity, deadline
        f = np.full
        self.t = f(capacity, np.nan)
        self.period = f(capacity, np.nan)
        self.robot_period = f(capacity, np.nan)
        self.compute = f(capacity, np.nan)
        self.sense_time = f(capacity + 1, np.nan)
        self.success_rate = f(capacity, np.nan)
        self.q = f((capacity, 7), np.nan)
        self.dq = f((capacity, 7), np.nan)
        self.tau_J = f((capacity, 7), np.nan)
        self.tau = f((capacity, 7), np.nan)
        self.tau_sent = f((capacity, 7), np.nan)
        self.wrench = f((capacity, 6), np.nan)
        self.f_n = f(capacity, np.nan)
        self.written = np.zeros(capacity + 1, dtype=bool)
        self.t0: float | None = None

    def sensed(self, k, state, q, dq, w, f_n, period, robot_period):
        if k >= self.capacity:
            return
        t = state.time.to_sec()
        if self.t0 is None:
            self.t0 = t
        self.t[k] = t - self.t0
        self.period[k] = period
        self.robot_period[k] = robot_period
        self.success_rate[k] = state.control_command_success_rate
        self.q[k] = q
        self.dq[k] = dq
        self.tau_J[k] = state.tau_J
        self.wrench[k] = w
        self.f_n[k] = f_n

    def command(self, k, compute, tau, sent):
        if k >= self.capacity:
            return
        self.compute[k] = compute
        self.tau[k] = tau
        self.tau_sent[k] = sent

    def arrays(self, k: int) -> dict[str, np.ndarray]:
        # the samples sensed: one more than commanded when the run ended in sense()
        k = min(k + (1 if k < self.capacity and np.isfinite(self.t[k]) else 0), self.capacity)
        out = {name: getattr(self, name)[:k].copy() for name in
               ("t", "period", "robot_period", "compute", "sense_time", "success_rate", "q",
                "dq", "tau_J", "tau", "tau_sent", "wrench", "f_n", "written")}
        out["missed"] = out["robot_period"] > self.deadline + 1e-9
        out["robot_t0"] = np.array(np.nan if self.t0 is None else self.t0)
        return out
