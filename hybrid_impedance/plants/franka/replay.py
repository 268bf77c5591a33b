"""A stand-in for pylibfranka that replays recorded robot states: the plant's cycle, no robot.

:class:`ReplayDriver` has the part of pylibfranka's API the Franka plant uses
(``Robot``, its ``read_once``, ``load_model``, ``set_collision_behavior``,
``start_torque_control`` and ``start_joint_position_control``; the active
control's ``readOnce`` and ``writeOnce``; ``Torques``, ``JointPositions``,
``RobotMode``, ``RealtimeConfig``, ``ControllerMode`` and the exception types).
Its ``readOnce`` returns the recording's states one per call (the last repeated
after the end), paced at 1 kHz when asked (sleep, then spin to each
millisecond: the robot owns the clock), and its ``writeOnce`` keeps the command.
No socket, no simulator: the commands do not move the recorded arm, so what it
measures is the plant's own computation per cycle (``benchmarks/realtime.py``),
and what it checks is that two implementations of that computation send the
same torques from the same states (``tests/test_franka_cycle.py``).

Pass it as ``FrankaPlant(..., driver=ReplayDriver(recording))``; the plant then
asks the driver's :meth:`ReplayDriver.probe` instead of probing in a child
process (which imports the real pylibfranka). Like franky-sim's, the replayed
``Model.gravity`` returns zeros, so ``gravity: auto`` takes the nominal model.
The states' array fields are returned as new lists on every access, as
pylibfranka's pybind11 properties do (measured: ``state.q`` 0.3 µs).
"""

from __future__ import annotations

import enum
import os
import time
from dataclasses import dataclass

import numpy as np

__all__ = ["Recording", "ReplayDriver", "ReplayState"]


@dataclass(frozen=True)
class Recording:
    """Robot states to replay, one row per 1 ms cycle.

    Attributes:
        q: (K, 7) joint angles, rad.
        dq: (K, 7) joint velocities, rad/s.
        tau_J: (K, 7) measured link-side joint torques, N·m.
    """

    q: np.ndarray
    dq: np.ndarray
    tau_J: np.ndarray

    def __post_init__(self):
        for name in ("q", "dq", "tau_J"):
            a = np.ascontiguousarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[1] != 7 or len(a) != len(self.q):
                raise ValueError(f"Recording.{name} must be (K, 7) like q, got {a.shape}")
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return len(self.q)

    def held(self, lead_in: int) -> Recording:
        """This recording after ``lead_in`` copies of its first state (the arm standing still).

        The plant's approach move and tare read states before the run's first
        sample; a lead-in of the first state (at rest: q̇ = 0) stands for them.
        """
        rest = (self.q[:1], np.zeros((1, 7)), self.tau_J[:1])
        return Recording(*(np.vstack([np.repeat(r, lead_in, axis=0), a])
                           for r, a in zip(rest, (self.q, self.dq, self.tau_J), strict=True)))

    @classmethod
    def from_record(cls, record: dict[str, np.ndarray]) -> Recording:
        """The states of a Franka plant's per-cycle record (:meth:`FrankaPlant.record`)."""
        return cls(record["q"], record["dq"], record["tau_J"])


class RobotMode(enum.Enum):
    """libfranka's ``RobotMode`` (the members the plant reads)."""

    Other = 0
    Idle = 1
    Move = 2
    Guiding = 3
    Reflex = 4
    UserStopped = 5
    AutomaticErrorRecovery = 6


class RealtimeConfig(enum.Enum):
    """libfranka's ``RealtimeConfig``."""

    kEnforce = 0
    kIgnore = 1


class ControllerMode(enum.Enum):
    """libfranka's ``ControllerMode``."""

    JointImpedance = 0
    CartesianImpedance = 1


class FrankaException(RuntimeError):
    """libfranka's exception root."""


class NetworkException(FrankaException):
    """The link is gone."""


class ControlException(FrankaException):
    """A reflex."""


class CommandException(FrankaException):
    """A refused command."""


class InvalidOperationException(FrankaException):
    """A call out of order."""


class RealtimeException(FrankaException):
    """No real-time scheduling."""


class Duration:
    """libfranka's ``Duration`` (ms ticks)."""

    __slots__ = ("ms",)

    def __init__(self, ms: int):
        self.ms = ms

    def to_sec(self) -> float:
        """Seconds."""
        return self.ms * 1e-3


class Torques:
    """libfranka's torque command: ``tau_J`` (7,) N·m and ``motion_finished``."""

    __slots__ = ("motion_finished", "tau_J")

    def __init__(self, tau_J):
        self.tau_J = list(tau_J)
        self.motion_finished = False


class JointPositions:
    """libfranka's joint position command: ``q`` (7,) rad and ``motion_finished``."""

    __slots__ = ("motion_finished", "q")

    def __init__(self, q):
        self.q = list(q)
        self.motion_finished = False


_Mode = RobotMode  # the type (ReplayDriver.RobotMode is the same class as an attribute)
_EYE16 = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]


class ReplayState:
    """One recorded ``RobotState``: its array fields are new lists per access, as pylibfranka's."""

    __slots__ = ("_dq", "_q", "_tau_J", "control_command_success_rate", "robot_mode", "time")

    def __init__(self, q: np.ndarray, dq: np.ndarray, tau_J: np.ndarray, ms: int,
                 mode: RobotMode = RobotMode.Move):
        self._q, self._dq, self._tau_J = q, dq, tau_J
        self.time = Duration(ms)
        self.robot_mode = mode
        self.control_command_success_rate = 1.0

    q = property(lambda self: self._q.tolist(), doc="(7,) rad, a new list")
    dq = property(lambda self: self._dq.tolist(), doc="(7,) rad/s, a new list")
    tau_J = property(lambda self: self._tau_J.tolist(), doc="(7,) N·m, a new list")
    O_T_EE = property(lambda self: list(_EYE16), doc="not replayed: the identity")
    EE_T_K = property(lambda self: list(_EYE16), doc="not replayed: the identity")
    O_F_ext_hat_K = property(lambda self: [0.0] * 6, doc="not replayed: zero, as franky-sim's")
    last_motion_errors = ""
    current_errors = ""


class _Model:
    """libfranka's ``Model``: gravity zero, as franky-sim's (the plant takes the nominal one)."""

    def gravity(self, state) -> list[float]:
        return [0.0] * 7


class _ActiveControl:
    """The active control: readOnce gives the next recorded state, writeOnce keeps the command."""

    def __init__(self, driver: ReplayDriver):
        self.driver = driver
        if driver.fifo:  # libfranka's kEnforce: the control thread at a SCHED_FIFO priority
            driver._policy = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(driver.fifo))

    def readOnce(self):  # noqa: N802 (libfranka's name)
        """(the next state, 1 ms), paced to the next millisecond when the driver paces."""
        d = self.driver
        if d.pace:
            clock, tick = time.perf_counter_ns, d._tick + 1_000_000
            now = clock()
            if now > tick:  # late (or the first read): the clock restarts here
                tick = now
            while clock() < tick - 50_000:  # sleep most of the millisecond, spin the rest
                time.sleep(2e-5)
            while clock() < tick:
                pass
            d._tick = tick
        state = d.state(d.reads)
        d.reads += 1
        if d.reads <= len(d.read_ns):
            d.read_ns[d.reads - 1] = time.perf_counter_ns()
        return state, Duration(1)

    def writeOnce(self, cmd) -> None:  # noqa: N802
        """Keep the command (and when it was given)."""
        d = self.driver
        if d.writes < len(d.write_ns):
            d.write_ns[d.writes] = time.perf_counter_ns()
        d.writes += 1
        d.last_command = cmd
        if cmd.motion_finished and d._policy is not None:  # the motion's end: as before
            os.sched_setscheduler(0, *d._policy)
            d._policy = None


class ReplayDriver:
    """A pylibfranka stand-in that replays a :class:`Recording` (the module's docstring).

    Args:
        recording: the states, one per readOnce.
        pace: pace readOnce at 1 kHz (sleep, then spin to each millisecond).
        fifo: 0, or a SCHED_FIFO priority (1–99) the calling thread runs at from the
            start of a motion to its ``motion_finished`` command, as libfranka's
            ``RealtimeConfig.kEnforce`` runs its control loop (needs the right to, e.g. root).
        capacity: readOnce and writeOnce times kept (``read_ns``, ``write_ns``).

    Attributes:
        reads, writes: how many readOnce and writeOnce calls were made.
        read_ns: (capacity,) int64 ``perf_counter_ns`` as each readOnce returned.
        write_ns: (capacity,) int64 ``perf_counter_ns`` as each writeOnce was called.
        last_command: the last command written (``Torques`` or ``JointPositions``).
    """

    RobotMode = RobotMode
    RealtimeConfig = RealtimeConfig
    ControllerMode = ControllerMode
    FrankaException = FrankaException
    NetworkException = NetworkException
    ControlException = ControlException
    CommandException = CommandException
    InvalidOperationException = InvalidOperationException
    RealtimeException = RealtimeException
    Torques = Torques
    JointPositions = JointPositions
    Duration = Duration

    def __init__(self, recording: Recording, pace: bool = False, fifo: int = 0,
                 capacity: int = 200_000):
        self.recording = recording
        self.pace = pace
        self.fifo = int(fifo)
        self._policy: tuple | None = None
        self.reads = self.writes = 0
        self.read_ns = np.zeros(capacity, dtype=np.int64)
        self.write_ns = np.zeros(capacity, dtype=np.int64)
        self.last_command = None
        self._tick = 0
        driver = self

        class Robot:
            """pylibfranka's ``Robot`` on the recording."""

            def __init__(self, host: str, config=None):
                self.host = host

            def read_once(self) -> ReplayState:
                return driver.state(0, RobotMode.Idle)

            def set_collision_behavior(self, *thresholds) -> None:
                pass

            def load_model(self) -> _Model:
                return _Model()

            def start_torque_control(self) -> _ActiveControl:
                return _ActiveControl(driver)

            def start_joint_position_control(self, mode) -> _ActiveControl:
                return _ActiveControl(driver)

            def stop(self) -> None:
                pass

        self.Robot = Robot

    def state(self, i: int, mode: _Mode = _Mode.Move) -> ReplayState:
        """The i-th recorded state (the last one after the end)."""
        rec = self.recording
        j = min(i, len(rec) - 1)
        return ReplayState(rec.q[j], rec.dq[j], rec.tau_J[j], i, mode)

    def probe(self, host: str, timeout: float, interrupted=lambda: None):
        """What :func:`~hybrid_impedance.plants.franka.probe` answers: the first state, Idle."""
        from .connection import RobotAnswer

        return RobotAnswer("Idle", self.recording.q[0].copy(), 0.0)
