"""The Franka plant's options, plain values (this module loads neither libfranka nor MuJoCo)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

#: How the plant treats real-time scheduling (libfranka's RealtimeConfig).
REALTIME_MODES = ("ignore", "enforce")
#: Where the contact wrench that ``sense()`` returns comes from.
WRENCH_SOURCES = ("observer", "robot")
#: Which gravity model the commanded torque takes out (the robot adds its own).
GRAVITY_MODELS = ("auto", "nominal", "libfranka")
#: ``torque``: the controller drives the arm; ``shadow``: libfranka's joint impedance holds it
#: and the controller's torques are recorded, never sent.
MODES = ("torque", "shadow")
#: ``compiled``: the plant's per-cycle work in numba kernels (:mod:`hybrid_impedance.kernels.
#: franka`); ``python``: the same equations in numpy, the reference.
CYCLES = ("compiled", "python")

# Franka's documented FR3 limits (Franka's "Robot and interface specifications").
FR3_TAU_MAX = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)          # N·m
FR3_DQ_MAX = (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26)           # rad/s
FR3_Q_MIN = (-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159)  # rad
FR3_Q_MAX = (2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159)      # rad
# libfranka's example thresholds (examples_common: setDefaultBehavior): the floor of the
# task-derived ones (FrankaPlant.bind_task).
LIBFRANKA_TORQUE_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)    # N·m
LIBFRANKA_FORCE_THRESHOLDS = (20.0, 20.0, 20.0, 25.0, 25.0, 25.0)           # N, N·m
#: libfranka's ``kMaxTorqueRate`` (include/franka/rate_limiting.h: 1000 − kLimitEps per
#: joint, kLimitEps = 1e-3), N·m/s; Franka's FR3 limit of the joint torque's derivative.
FR3_TAU_RATE_MAX = (1000.0 - 1e-3,) * 7
#: libfranka's ``kDefaultCutoffFrequency`` (include/franka/lowpass_filter.h), Hz: the cutoff
#: ``Robot::control`` filters a torque command with by default.
LIBFRANKA_CUTOFF = 100.0
#: libfranka's ``kMaxCutoffFrequency``, Hz: at or above it the filter is off.
LIBFRANKA_MAX_CUTOFF = 1000.0


def _optional_vec(name: str, value, n: int, positive: bool = True):
    """None, or n finite floats (> 0 when ``positive``)."""
    if value is None:
        return None
    v = _tuple(name, value, n)
    if not all(np.isfinite(v)) or (positive and not all(x > 0 for x in v)):
        raise ParameterError(name, f"must be {'> 0 and ' if positive else ''}finite, got "
                             f"{list(v)}")
    return v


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
        mode: ``torque`` (the controller's torque is sent) or ``shadow``
            (libfranka's joint impedance moves the arm to the start posture
            and holds it there; the controller runs on the live measurements
            and every torque it would send is recorded, none is sent: the
            first step on a real arm, docs/robots.md).
        connect_timeout: s the robot has to answer a connection (a probe in
            a child process, since libfranka's ``connect`` blocks without a
            timeout and signals cannot end it); then one line and exit 3.
        gravity: the gravity taken out of the command (the robot adds its
            own): ``auto`` (default: libfranka's ``Model.gravity``, exact by
            construction on a real arm; the nominal model when libfranka's
            returns zeros, as franky-sim's does, with a logged line),
            ``nominal`` (the nominal Pinocchio model's g(q)) or ``libfranka``.
        rate_limit: limit every command's rate to libfranka's
            ``kMaxTorqueRate`` per joint, as ``franka::limitRate`` does.
        cutoff_frequency: Hz of libfranka's first-order ``lowpassFilter``
            on every command (before the rate limit, as ``Robot::control``);
            None: no filter (libfranka's default is ``LIBFRANKA_CUTOFF`` = 100).
        handover_time: s over which the command blends from the hold's
            joint PD to the controller's torque at the run's start
            (a C¹ ramp); 0: a step (still rate-limited).
        max_contact_force: N; an estimated contact force above it stops
            the run (exit 3, samples kept). None: from the task,
            1.5 × its largest force target + 5 N.
        collision_margin: N above the contact-force ceiling where Franka's
            lower collision thresholds sit when they come from the task.
        approach_speed: m/s, the largest tool speed towards the surface
            before the first contact; None: the speed whose impact on the
            surface (stiffness ``surface_stiffness``, the tool's effective mass
            m) stays under the upper (reflex) force threshold: F = v √(k m).
        surface_stiffness: N/m for the approach bound; None: the wall's.
        workspace_min, workspace_max: (3,) world m, a box the tool must stay
            in; None: the task's reference path's box ± ``workspace_margin``.
        workspace_margin: m (see above).
        allow_unbounded_learning: run the network's unbounded on-line rule
            (the paper's ``backprop``) on this robot; off by default.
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
            collision behaviour, N·m (set before torque control); None
            (default): from the task (:meth:`FrankaPlant.bind_task`).
        lower_force_thresholds, upper_force_thresholds: (6,) likewise, N and
            N·m; None: from the task.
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
        cycle: ``compiled`` (default: the observer, the wrench, the envelope,
            the shaping and the limits of each cycle in two numba kernels,
            docs/robots.md "The cycle's budget") or ``python`` (the same
            equations in numpy: the reference the compiled cycle is tested
            against). ``wrench: robot`` and shadow mode always take the Python path.
    """

    host: str = "127.0.0.1"
    realtime: str = "ignore"
    wrench: str = "observer"
    mode: str = "torque"
    connect_timeout: float = 5.0
    gravity: str = "auto"
    observer_gain: float = 50.0
    tare_time: float = 0.3
    move_speed: float = 0.3
    move_kp: tuple[float, ...] = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
    move_kd: tuple[float, ...] = (50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0)
    contact_threshold: float = 1.0
    lower_torque_thresholds: tuple[float, ...] | None = None
    upper_torque_thresholds: tuple[float, ...] | None = None
    lower_force_thresholds: tuple[float, ...] | None = None
    upper_force_thresholds: tuple[float, ...] | None = None
    rate_limit: bool = True
    cutoff_frequency: float | None = None
    handover_time: float = 0.1
    max_contact_force: float | None = None
    collision_margin: float = 5.0
    approach_speed: float | None = None
    surface_stiffness: float | None = None
    workspace_min: tuple[float, ...] | None = None
    workspace_max: tuple[float, ...] | None = None
    workspace_margin: float = 0.1
    allow_unbounded_learning: bool = False
    tau_margin: float = 1.0
    dq_max_scale: float = 0.9
    q_margin: float = 0.02
    max_missed: int = 20
    deadline: float = 1.5e-3
    freeze_gc: bool = True
    cycle: str = "compiled"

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
        if self.cycle not in CYCLES:
            raise ParameterError("cycle", f"unknown cycle '{self.cycle}'; valid: "
                                 f"{', '.join(CYCLES)}")
        if self.mode not in MODES:
            raise ParameterError("mode", f"unknown mode '{self.mode}'; valid: "
                                 f"{', '.join(MODES)}")
        for name in ("observer_gain", "move_speed", "deadline", "contact_threshold",
                     "connect_timeout", "collision_margin"):
            if not getattr(self, name) > 0:
                raise ParameterError(name, f"must be > 0, got {getattr(self, name)}")
        if not self.tare_time >= 0:
            raise ParameterError("tare_time", f"must be >= 0 s, got {self.tare_time}")
        for name, n in (("lower_torque_thresholds", 7), ("upper_torque_thresholds", 7),
                        ("lower_force_thresholds", 6), ("upper_force_thresholds", 6),
                        ("workspace_min", 3), ("workspace_max", 3)):
            object.__setattr__(self, name, _optional_vec(name, getattr(self, name), n,
                                                         not name.startswith("workspace")))
        for lo, hi in (("lower_torque_thresholds", "upper_torque_thresholds"),
                       ("lower_force_thresholds", "upper_force_thresholds")):
            a, b = getattr(self, lo), getattr(self, hi)
            if (a is None) != (b is None):
                raise ParameterError(hi, f"give both {lo} and {hi}, or neither (from the task)")
            if a is not None and b is not None and any(x >= y for x, y in zip(a, b, strict=True)):
                raise ParameterError(hi, f"must be > {lo} on every axis (lower < upper: "
                                     "the robot flags contact before its reflex)")
        a, b = self.workspace_min, self.workspace_max
        if (a is None) != (b is None):
            raise ParameterError("workspace_max", "give both workspace_min and workspace_max, "
                                 "or neither (from the task)")
        if a is not None and b is not None and any(x >= y for x, y in zip(a, b, strict=True)):
            raise ParameterError("workspace_max", "must be > workspace_min on every axis")
        for name in ("max_contact_force", "approach_speed", "surface_stiffness",
                     "cutoff_frequency"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ParameterError(name, f"must be > 0 (or omitted), got {v}")
        for name in ("handover_time", "workspace_margin"):
            if not getattr(self, name) >= 0:
                raise ParameterError(name, f"must be >= 0, got {getattr(self, name)}")
        if not 0 < self.tau_margin <= 1:
            raise ParameterError("tau_margin", f"must be in (0, 1], got {self.tau_margin}")
        if not 0 < self.dq_max_scale <= 1:
            raise ParameterError("dq_max_scale", f"must be in (0, 1], got {self.dq_max_scale}")
        if not 0 <= self.q_margin < 0.5:
            raise ParameterError("q_margin", f"must be in [0, 0.5) rad, got {self.q_margin}")
        if not (isinstance(self.max_missed, int) and self.max_missed >= 1):
            raise ParameterError("max_missed", f"must be an integer >= 1, got "
                                 f"{self.max_missed!r}")
