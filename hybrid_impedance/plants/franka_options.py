"""The Franka plant's options, plain values (this module loads neither libfranka nor MuJoCo)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError

#: How the plant treats real-time scheduling (libfranka's RealtimeConfig).
REALTIME_MODES = ("ignore", "enforce")
#: Where the contact wrench that ``sense()`` returns comes from.
WRENCH_SOURCES = ("observer", "robot")
#: Which gravity model the commanded torque takes out (the robot adds its own).
GRAVITY_MODELS = ("nominal", "libfranka")

# Franka's documented FR3 limits (Franka's "Robot and interface specifications").
FR3_TAU_MAX = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)          # N·m
FR3_DQ_MAX = (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26)           # rad/s
FR3_Q_MIN = (-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159)  # rad
FR3_Q_MAX = (2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159)      # rad
# libfranka's example thresholds (examples_common: setDefaultBehavior), scaled.
_TORQUE_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)    # N·m
_FORCE_THRESHOLDS = (20.0, 20.0, 20.0, 25.0, 25.0, 25.0)           # N, N·m


def _tuple(name: str, value, n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except TypeError:
        out = (float(value),) * n
    if len(out) != n:
        raise ParameterError(name, f"needs {n} values, got {len(out)}")
    return out


@dataclass(frozen=True)
class FrankaOptions:
    """Settings of the Franka plant (:class:`~hybrid_impedance.plants.franka.FrankaPlant`).

    Attributes:
        host: the robot's (or franky-sim's) address.
        realtime: ``ignore`` (libfranka's kIgnore: any scheduler; for the
            simulator and for tests) or ``enforce`` (kEnforce: the process
            must be able to get SCHED_FIFO, i.e. a PREEMPT_RT kernel and
            rtprio rights; checked before anything moves).
        wrench: ``observer`` (the generalized-momentum observer on q, q̇ and
            the measured joint torque with the nominal model, mapped to the
            tool through its Jacobian) or ``robot`` (Franka's own estimate
            ``O_F_ext_hat_K``; zero on franky-sim).
        gravity: the gravity taken out of the command, ``nominal`` (the
            nominal Pinocchio model's g(q)) or ``libfranka`` (libfranka's
            ``Model.gravity``: the robot's own model; zeros on franky-sim).
        observer_gain: K_O of the momentum observer, 1/s.
        tare_time: s of holding still at the start posture, after the
            approach move; the observer's mean residual over it is taken as
            its zero (as a wrist sensor is tared).
        move_speed: peak joint speed of the approach move, rad/s.
        move_kp, move_kd: (7,) joint PD of the approach move and the hold,
            N·m/rad and N·m·s/rad (libfranka's joint impedance example's).
        contact_threshold: N; the estimated normal force above which
            ``Measurement.f_contact`` reports contact.
        lower_torque_thresholds, upper_torque_thresholds: (7,) Franka's
            collision behaviour, N·m (set before torque control).
        lower_force_thresholds, upper_force_thresholds: (6,) likewise, N and N·m.
        tau_margin: fraction of Franka's joint torque limits a command may
            reach (the check before every write).
        dq_max_scale: fraction of Franka's joint velocity limits the
            measured velocity may reach.
        q_margin: rad kept from Franka's joint position limits.
        max_missed: consecutive missed deadlines after which the watchdog
            stops the run.
        deadline: s; a cycle whose period on the robot's clock (libfranka's
            readOnce period: the robot's ticks since the last state read)
            exceeds it missed at least one 1 ms tick.
        freeze_gc: freeze and disable Python's collector while the arm is
            commanded (restored after).
    """

    host: str = "127.0.0.1"
    realtime: str = "ignore"
    wrench: str = "observer"
    gravity: str = "nominal"
    observer_gain: float = 50.0
    tare_time: float = 0.3
    move_speed: float = 0.3
    move_kp: tuple[float, ...] = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
    move_kd: tuple[float, ...] = (50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0)
    contact_threshold: float = 1.0
    lower_torque_thresholds: tuple[float, ...] = _TORQUE_THRESHOLDS
    upper_torque_thresholds: tuple[float, ...] = _TORQUE_THRESHOLDS
    lower_force_thresholds: tuple[float, ...] = _FORCE_THRESHOLDS
    upper_force_thresholds: tuple[float, ...] = _FORCE_THRESHOLDS
    tau_margin: float = 1.0
    dq_max_scale: float = 0.9
    q_margin: float = 0.02
    max_missed: int = 20
    deadline: float = 1.5e-3
    freeze_gc: bool = True

    def __post_init__(self):
        if not isinstance(self.host, str) or not self.host:
            raise ParameterError("host", "needs the robot's address, e.g. 172.16.0.2")
        if self.realtime not in REALTIME_MODES:
            raise ParameterError("realtime", f"unknown mode '{self.realtime}'; valid: "
                                 f"{', '.join(REALTIME_MODES)}")
        if self.wrench not in WRENCH_SOURCES:
            raise ParameterError("wrench", f"unknown source '{self.wrench}'; valid: "
                                 f"{', '.join(WRENCH_SOURCES)}")
        if self.gravity not in GRAVITY_MODELS:
            raise ParameterError("gravity", f"unknown model '{self.gravity}'; valid: "
                                 f"{', '.join(GRAVITY_MODELS)}")
        for name in ("move_kp", "move_kd"):
            v = _tuple(name, getattr(self, name), 7)
            if not all(x > 0 for x in v):
                raise ParameterError(name, f"must be > 0, got {list(v)}")
            object.__setattr__(self, name, v)
        for name in ("observer_gain", "move_speed", "deadline", "contact_threshold"):
            if not getattr(self, name) > 0:
                raise ParameterError(name, f"must be > 0, got {getattr(self, name)}")
        if not self.tare_time >= 0:
            raise ParameterError("tare_time", f"must be >= 0 s, got {self.tare_time}")
        for name, n in (("lower_torque_thresholds", 7), ("upper_torque_thresholds", 7),
                        ("lower_force_thresholds", 6), ("upper_force_thresholds", 6)):
            v = _tuple(name, getattr(self, name), n)
            if not all(x > 0 for x in v):
                raise ParameterError(name, f"must be > 0, got {list(v)}")
            object.__setattr__(self, name, v)
        for lo, hi in (("lower_torque_thresholds", "upper_torque_thresholds"),
                       ("lower_force_thresholds", "upper_force_thresholds")):
            if any(a > b for a, b in zip(getattr(self, lo), getattr(self, hi), strict=True)):
                raise ParameterError(hi, f"must be >= {lo} on every axis")
        if not 0 < self.tau_margin <= 1:
            raise ParameterError("tau_margin", f"must be in (0, 1], got {self.tau_margin}")
        if not 0 < self.dq_max_scale <= 1:
            raise ParameterError("dq_max_scale", f"must be in (0, 1], got {self.dq_max_scale}")
        if not 0 <= self.q_margin < 0.5:
            raise ParameterError("q_margin", f"must be in [0, 0.5) rad, got {self.q_margin}")
        if not (isinstance(self.max_missed, int) and self.max_missed >= 1):
            raise ParameterError("max_missed", f"must be an integer >= 1, got "
                                 f"{self.max_missed!r}")
