"""Passivity layers of the hybrid law: an energy tank and an oscillation guard.

Both sit between the outer law (eq 11–14) and the inverse dynamics (eq 15),
where Φ joins ẍ_t, and are off unless a config asks for them
(``controller.passivity``, ``controller.guard``). docs/passivity.md has the
derivation and the choices; the kernels are :mod:`hybrid_impedance.kernels.passivity`.

**Energy tank** (Ferraguti, Secchi & Fantuzzi, ICRA 2013; Schindlbeck &
Haddadin, ICRA 2015; the smooth gate after Kronander & Billard, RA-L 2016).
With an ideal inner loop the task rows render, per force row f and impedance row i,

    (M_d/κ_f) ẍ_f + (κ_b/κ_f) B_d ẋ_f = α f_d − f_e + α (M_d/κ_f) Φ_f
    M_d ë_i + B_d ė_i + K_d e_i = −α M_d Φ_i,

a passive mass–damper (–spring) system driven by the active terms f_d, Φ and a
compensator's joint torque τ_c. Their power p (:func:`~hybrid_impedance.kernels.
passivity.tank_step`) is paid from a tank of energy T ∈ [0, T_max], which is
refilled by the impedance rows' dissipation h = Σ_i B_d ė_i² (and, with
``harvest: all``, the force rows' damping): T⁺ = min(T_max, T + dt (h − α p)).
α = 1 while T is above ``high``, falls smoothly to 0 at ``low``, and is lowered
further so that no period draws more than T. So, over any window [a, b] of the
rendered system, the energy delivered into the environment, ∫ f_e ẋ, is at most
S(a) + T(a) + ∫ h: the rendered storage, the tank's energy and what it harvested.

**Oscillation guard** (after the frequency-domain stability observers of
Dimeas & Aspragathos, IEEE Trans. Haptics 2016, which fzi's cartesian_controllers
pull requests #84/#88 set out to add). A sliding DFT of the measured force f_e
on the force rows over a window of N samples gives, each sample, the
mean-square force in a band [f_lo, f_hi] above the force loop's bandwidth
(Hann-windowed bins). Above ``threshold`` (RMS, N) for ``persist`` samples it
lowers the force gain κ_f towards ``force_gain_min`` and raises the damping
factor κ_b towards ``damping_max`` (ramped over ``ramp`` s), logging the
frequency of the strongest bin; below ``release`` × threshold for ``hold`` s
it restores them (hysteresis).
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from ..errors import ParameterError
from ..kernels import passivity as _kp
from ..process_env import environment

__all__ = ["EnergyTank", "LayerEvent", "LayerLog", "OscillationGuard", "PassivityLayers",
           "TaskEnergy", "python_layers", "python_layers_forced", "task_energy"]

#: The environment variable that, set to ``python``, runs the layers from Python.
LAYERS_PATH_VARIABLE = "HIC_LAYERS_PATH"


@contextlib.contextmanager
def python_layers() -> Iterator[None]:
    """Within the block (and in processes started in it), the layers run from Python.

    The controller then offers no compiled pieces while a layer is on, so the
    run takes the period that calls :meth:`PassivityLayers.apply` between the
    controller's kernels (a compiled compensator's kernel still runs): the
    reference the compiled step's layers are tested against. Sets
    :data:`LAYERS_PATH_VARIABLE` too, so sweep workers started inside follow it.
    """
    with environment({LAYERS_PATH_VARIABLE: "python"}):  # this process and those it starts
        yield


def python_layers_forced() -> bool:
    """True inside :func:`python_layers` or with ``HIC_LAYERS_PATH=python``."""
    return os.environ.get(LAYERS_PATH_VARIABLE) == "python"



@dataclass(frozen=True)
class TaskEnergy:
    """The energy scale of a task, J: the tank's default bound (:func:`task_energy`).

    Attributes:
        spring: Σ_i ½ K_d,i Δ_i² over the impedance rows, J (Δ_i the reference's
            largest excursion on row i from its start, m or rad).
        force: Σ_f f_d,max,f² / K_d,f over the force rows, J (the work of the largest
            target force over the stroke at which the row's own stiffness would balance it).
    """

    spring: float
    force: float

    @property
    def total(self) -> float:
        """The two terms together, J."""
        return self.spring + self.force


def task_energy(force_mask: np.ndarray, Kd: np.ndarray, x_d: np.ndarray,
                f_d: np.ndarray) -> TaskEnergy:
    """The energy a task's own impedance exchanges over its reference: the tank's scale.

    The tank pays the active terms (f_d, Φ, τ_c) and is refilled by the impedance
    rows' damping; Ferraguti, Secchi & Fantuzzi (ICRA 2013) and Schindlbeck &
    Haddadin (ICRA 2015) leave its bound a design parameter, to be chosen from the
    energy the task needs. This is that energy, read from the task alone (the
    controller knows neither the surface nor the true arm):

        E = Σ_i ½ K_d,i max_t (x_d,i(t) − x_d,i(0))²  +  Σ_f max_t f_d,f(t)² / K_d,f

    the first term the energy the impedance rows' spring (eq 12) stores when the
    reference has run to its largest excursion with the tool held at its start, the
    most the passive impedance law can itself release into the environment; the
    second the work of the force rows' largest target force over the stroke
    f_d,max / K_d,f (the target impedance's stiffness on that axis; the force law,
    eq 10–11, has no spring of its own). A tank of this size lets a compensator
    inject as much energy as the plain impedance law could deliver through its own
    spring, no more; it scales with the arm's task (the shipped tasks: the paper's arm
    23.7 J, the UR5 8.7 J, the Panda 12.8 J) where a bound fixed in joules does not
    (docs/passivity.md).

    Args:
        force_mask: (m,) True on force rows.
        Kd: (m,) the target stiffness, N/m (N·m/rad on rotational rows).
        x_d: (N, m) the reference's task coordinates, m (rad).
        f_d: (N, m) the desired force, N (N·m); force rows only are read.

    Returns:
        The two terms.
    """
    force = np.asarray(force_mask, dtype=bool)
    Kd = np.asarray(Kd, dtype=float)
    x_d, f_d = np.atleast_2d(np.asarray(x_d, float)), np.atleast_2d(np.asarray(f_d, float))
    reach = np.max(np.abs(x_d - x_d[:1]), axis=0) if x_d.size else np.zeros(Kd.size)
    f_max = np.max(np.abs(f_d), axis=0) if f_d.size else np.zeros(Kd.size)
    spring = float(np.sum(0.5 * Kd[~force] * reach[~force] ** 2))
    work = float(np.sum(np.where(Kd[force] > 0, f_max[force] ** 2
                                 / np.where(Kd[force] > 0, Kd[force], 1.0), 0.0)))
    return TaskEnergy(spring, work)


@dataclass(frozen=True)
class EnergyTank:
    """The energy tank's settings (``controller.passivity``).

    Attributes:
        type: ``energy_tank``.
        bound: T_max, J: the most the tank holds (harvest beyond it is dissipated);
            None (the default): the task's energy (:func:`task_energy`), resolved by
            the builder with :meth:`resolved`.
        initial: T(0), J (None: ``bound``).
        low: J, the energy at and below which the active terms are off (α = 0).
        high: J, the energy at and above which they act in full (α = 1); None (the
            default): ``bound`` / 4 (the terms act in full while a quarter of the
            tank is left).
        harvest: ``impedance`` (the impedance rows' B_d ė², as the issue says) or
            ``all`` (the force rows' damping (κ_b/κ_f) B_d ẋ² too).
    """

    type: Literal["energy_tank"] = "energy_tank"
    bound: float | None = None
    initial: float | None = None
    low: float = 0.0
    high: float | None = None
    harvest: Literal["impedance", "all"] = "impedance"

    def __post_init__(self):
        if self.bound is not None and not (math.isfinite(self.bound) and self.bound > 0):
            raise ParameterError("bound", f"must be a positive energy in J, got {self.bound}")
        for name in ("initial", "low", "high"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ParameterError(name, f"must be a non-negative energy in J, got {v}")
        if self.bound is not None:
            self._check(self.bound)

    def _check(self, bound: float) -> None:
        """The energies against a bound (given, or the task's)."""
        if self.initial is not None and not self.initial <= bound:
            raise ParameterError("initial", f"must be within [0, bound = {bound:g}] J, "
                                 f"got {self.initial}")
        high = 0.25 * bound if self.high is None else self.high
        if not self.low <= high <= bound:
            raise ParameterError("low", f"need 0 ≤ low ≤ high ≤ bound, got low {self.low:g}, "
                                 f"high {high:g}, bound {bound:g} J")

    def resolved(self, energy: TaskEnergy | float) -> EnergyTank:
        """These settings with ``bound`` (if None: the task's energy) and ``high`` filled in.

        Args:
            energy: the task's energy (:func:`task_energy`), J; read only when
                ``bound`` is None.

        Raises:
            ParameterError: at ``bound`` when the task's energy is not positive (no
                excursion and no target force: give a bound), or at ``initial``/``low``
                when they do not fit under the task's bound.
        """
        bound = self.bound
        if bound is None:
            bound = energy.total if isinstance(energy, TaskEnergy) else float(energy)
            if not (math.isfinite(bound) and bound > 0):
                raise ParameterError("bound", f"the task's energy is {bound:g} J (its reference "
                                     "has no excursion and no target force): give a bound in J")
            self._check(bound)
        high = 0.25 * bound if self.high is None else self.high
        return replace(self, bound=float(bound), high=float(high))

    @property
    def T0(self) -> float:
        """The tank's initial energy, J (a resolved tank's: :meth:`resolved`)."""
        if self.bound is None:
            raise ParameterError("bound", "the tank's bound is the task's energy: resolve it "
                                 "first (EnergyTank.resolved)")
        return self.bound if self.initial is None else float(self.initial)


#: Hz, the default band's lower edge: far above the force loops' bandwidth (the paper's
#: force follows a 3 s ramp, well under 1 Hz) and clear of DC by two bins of the
#: default 64 ms window (31 Hz); the 10⁶ N/m wall's bounce shows at 47–125 Hz.
BAND_LOW = 40.0
#: The default threshold's fraction of the task's largest target force: an oscillation of
#: a tenth of what the task asks for, RMS, is one a force controller should not keep (the
#: 1 N of the 10 N tasks the guard was first measured on).
THRESHOLD_FRACTION = 0.1


@dataclass(frozen=True)
class OscillationGuard:
    """The oscillation guard's settings (``controller.guard``).

    Attributes:
        type: ``oscillation``.
        band: [f_lo, f_hi], Hz: the band watched (above the force loop's bandwidth; at
            most the Nyquist rate 1/(2 dt); f_lo at least two bins, 2/window, above DC,
            where the Hann window's leakage of the mean force ends). None (the
            default): [:data:`BAND_LOW` Hz, the Nyquist rate of the control period]
            (:meth:`band_at`), so a faster or slower loop watches all it can see.
        window: s, the sliding DFT's length (bins 1/window Hz apart).
        threshold: N, the band's RMS force that engages the guard; None (the default):
            :data:`THRESHOLD_FRACTION` of the task's largest target force (1 N on the
            shipped 10 N tasks), resolved by the builder (:meth:`resolved`).
        release: the fraction of ``threshold`` below which it releases (< 1: hysteresis).
        persist: s above the threshold before it engages.
        hold: s below the release level before it restores the gains.
        force_gain_min: κ_f,min ∈ (0, 1], the lowest force-gain factor.
        damping_max: κ_b,max ≥ 1, the highest damping factor.
        ramp: s, the time to move a factor between 1 and its bound.
    """

    type: Literal["oscillation"] = "oscillation"
    band: tuple[float, float] | None = None
    window: float = 0.064
    threshold: float | None = None
    release: float = 0.5
    persist: float = 0.01
    hold: float = 0.2
    force_gain_min: float = 0.25
    damping_max: float = 4.0
    ramp: float = 0.02

    def __post_init__(self):
        if self.band is not None and not 0 < self.band[0] < self.band[1]:
            raise ParameterError("band", f"need 0 < f_lo < f_hi, got {list(self.band)} Hz")
        for name in ("window", "threshold", "ramp"):
            if name == "threshold" and self.threshold is None:
                continue
            if not getattr(self, name) > 0:
                raise ParameterError(name, f"must be positive, got {getattr(self, name)}")
        for name in ("persist", "hold"):
            if not getattr(self, name) >= 0:
                raise ParameterError(name, f"must be non-negative, got {getattr(self, name)}")
        if not 0 < self.release < 1:
            raise ParameterError("release", f"must be in (0, 1), got {self.release}")
        if not 0 < self.force_gain_min <= 1:
            raise ParameterError("force_gain_min", f"must be in (0, 1], got "
                                 f"{self.force_gain_min}")
        if not self.damping_max >= 1:
            raise ParameterError("damping_max", f"must be at least 1, got {self.damping_max}")

    def band_at(self, dt: float) -> tuple[float, float]:
        """The band watched at control period dt, Hz: ``band``, or [BAND_LOW, 1/(2 dt)]."""
        return (BAND_LOW, 0.5 / float(dt)) if self.band is None else \
            (float(self.band[0]), float(self.band[1]))

    def resolved(self, dt: float, f_max: float) -> OscillationGuard:
        """These settings with the band at period dt (:meth:`band_at`) and the threshold filled in.

        Args:
            dt: the control period, s.
            f_max: the task's largest target force on the force rows, N (read only
                when ``threshold`` is None).

        Raises:
            ParameterError: at ``threshold`` when it is None and the task asks for no
                force (nothing to scale it by: give one in N).
        """
        threshold = self.threshold
        if threshold is None:
            threshold = THRESHOLD_FRACTION * float(f_max)
            if not (math.isfinite(threshold) and threshold > 0):
                raise ParameterError("threshold", f"the task's largest target force is "
                                     f"{f_max:g} N: give the band's RMS threshold in N")
        return replace(self, band=self.band_at(dt), threshold=float(threshold))

    def bins(self, dt: float) -> tuple[int, int, int]:
        """(N, k0, k1): the window's samples and the band's first and last bins at period dt.

        The band is :meth:`band_at` dt's.

        Raises:
            ParameterError: ``band`` above the Nyquist rate of dt, or not clear of DC,
                or narrower than one bin.
        """
        N = max(4, round(self.window / dt))
        nyquist = 0.5 / dt
        lo, hi = self.band_at(dt)
        if hi > nyquist * (1 + 1e-9):
            raise ParameterError("band", f"f_hi {hi:g} Hz is above the Nyquist rate "
                                 f"{nyquist:g} Hz of the control period {dt:g} s")
        df = 1.0 / (N * dt)
        k0, k1 = max(2, math.ceil(lo / df - 1e-9)), min(N // 2, math.floor(hi / df + 1e-9))
        if lo < 2 * df * (1 - 1e-9):
            raise ParameterError("band", f"f_lo {lo:g} Hz is within two bins ({2 * df:g} Hz) "
                                 f"of DC for a window of {N} samples: raise f_lo or window")
        if k1 < k0:
            raise ParameterError("band", f"{[lo, hi]} Hz holds no bin of a "
                                 f"{N}-sample window ({df:g} Hz apart)")
        return N, k0, k1


@dataclass(frozen=True)
class LayerEvent:
    """Something a layer did (the simulation turns it into an event of the run).

    Attributes:
        t: time, s; kind: ``guard_engaged``, ``guard_released``, ``tank_empty``
            (α reached 0), ``tank_refilled``; values: context.
    """

    t: float
    kind: str
    values: dict = field(default_factory=dict)


@dataclass
class LayerLog:
    """Per-sample logs of the layers, (k,) each (what the tests and metrics read).

    Attributes:
        T: tank energy at each sample, J (before its draw); alpha: α.
        p: active power, W; h: harvested power, W.
        kappa_f, kappa_b: the guard's factors; band_rms: the band's RMS force, N.
    """

    T: np.ndarray
    alpha: np.ndarray
    p: np.ndarray
    h: np.ndarray
    kappa_f: np.ndarray
    kappa_b: np.ndarray
    band_rms: np.ndarray


class PassivityLayers:
    """The tank and/or the guard of one controller, acting on its steps.

    Args:
        tank: the tank's settings, resolved (a bound in J: :meth:`EnergyTank.resolved`),
            or None; guard: the guard's, or None.
        force_mask: (m,) True on force rows; Md, Bd, Kd: (m,) the impedance gains.
        dt: control period, s.
    """

    def __init__(self, tank: EnergyTank | None, guard: OscillationGuard | None,
                 force_mask: np.ndarray, Md: np.ndarray, Bd: np.ndarray, Kd: np.ndarray,
                 dt: float):
        self.tank, self.guard, self.dt = tank, guard, float(dt)
        self.force = np.asarray(force_mask, dtype=float)
        self.Md, self.Bd, self.Kd = (np.asarray(v, dtype=float) for v in (Md, Bd, Kd))
        self._rows = np.flatnonzero(self.force).astype(np.int64)
        # the kernel's arguments (placeholders of the right types for a layer that is off)
        self._tp, self._gp = np.zeros(5), np.zeros(8)
        self.N, self.k0, self.k1 = 1, 1, 0
        self._twiddle, self._weight = np.zeros(1, dtype=complex), np.zeros(1)
        self._scale = 0.0
        if tank is not None:
            if tank.bound is None:
                raise ParameterError("bound", "the tank's bound is the task's energy: give "
                                     "PassivityLayers a resolved tank (EnergyTank.resolved)")
            self.tank = tank = tank.resolved(tank.bound)  # ``high``'s default filled in
            self._tp = np.array([tank.bound, tank.low, tank.high,
                                 1.0 if tank.harvest == "all" else 0.0, self.dt])
        if guard is not None:
            if guard.threshold is None:
                raise ParameterError("threshold", "the guard's threshold is a fraction of the "
                                     "task's target force: give PassivityLayers a resolved "
                                     "guard (OscillationGuard.resolved)")
            N, k0, k1 = guard.bins(self.dt)
            self.N, self.k0, self.k1 = N, k0, k1
            ks = np.arange(k0 - 1, k1 + 2)
            self._twiddle = np.exp(2j * np.pi * ks / N)
            self._weight = np.where(np.arange(k0, k1 + 1) * 2 == N, 1.0, 2.0)
            self._scale = 8.0 / (3.0 * N * N)
            steps = lambda s: float(max(1, round(s / self.dt)))  # noqa: E731
            span_f, span_b = 1.0 - guard.force_gain_min, guard.damping_max - 1.0
            n_ramp = steps(guard.ramp)
            self._gp = np.array([guard.threshold ** 2, (guard.release * guard.threshold) ** 2,
                                 steps(guard.persist), steps(guard.hold), guard.force_gain_min,
                                 guard.damping_max, span_f / n_ramp, span_b / n_ramp])
        #: the layers' float64 workspace (kernels.passivity.LAYERS, then GUARD_BUFFERS):
        #: their parameters and state on both paths, sized and filled by reset()
        self.workspace = np.zeros(0)
        self.reset()

    def reset(self) -> None:
        """Start a run: the tank at T(0), the guard released with an empty history.

        The state is rewritten in place in the layers' workspace (:attr:`workspace`),
        which both paths share.
        """
        m, b = self.force.size, max(0, self.k1 - self.k0 + 1)
        a = len(self._rows) if self.guard is not None else 1
        L, G = _kp.LAYERS, _kp.GUARD_BUFFERS
        size = L.size(0, m) + G.size(self.N, a, 0, b + 2)
        if self.workspace.size != size:
            self.workspace = np.zeros(size)
        W = self.workspace
        W[:] = 0.0
        v = L.views(W, 0, m)
        v["has_tank"][0], v["has_guard"][0] = self.tank is not None, self.guard is not None
        v["N"][0], v["a"][0], v["bins"][0], v["scale"][0] = self.N, a, b + 2, self._scale
        v["tank"][:], v["guard"][:] = self._tp, self._gp
        v["force"][:], v["Md"][:], v["Bd"][:], v["Kd"][:] = self.force, self.Md, self.Bd, self.Kd
        T0 = self.tank.T0 if self.tank is not None else 0.0
        self._state, self._gstate, self._out = v["state"], v["gstate"], v["out"]
        self._state[:] = (T0, 1.0, 0.0, 0.0)  # kernels.passivity.LS_*
        self._gstate[:] = (0.0, 0.0, 1.0, 1.0)
        self._k_slot = L.slice("k", 0, m).start
        g = G.views(W[L.size(0, m):], self.N, a, 0, b + 2)
        self._ring = g["ring"].reshape(self.N, a)
        self._D = g["D"].view(complex).reshape(b + 2, a)
        tw = g["twiddle"].view(complex)
        tw[:self._twiddle.size] = self._twiddle
        self._twiddle_view = tw
        self._weight_view, self._per_bin = g["weight"][:b], g["per_bin"][:b]
        self._weight_view[:] = self._weight[:b]
        self._k = 0
        self._empty = False
        self._events: list[LayerEvent] = []
        self._log: list[tuple[float, ...]] = []
        #: the compiled step's log of this run (:meth:`compiled_log`), folded on reading
        self._compiled: np.ndarray | None = None

    @property
    def T(self) -> float:
        """The tank's energy now, J (0 without a tank)."""
        return float(self._state[_kp.LS_T])

    @property
    def events(self) -> list[LayerEvent]:
        """What the layers did this run, in time order (either path's)."""
        self._fold()
        return self._events

    def compiled_log(self, rows: int) -> np.ndarray:
        """A fresh log for a compiled run of up to ``rows`` samples (the compiled step's).

        The compiled step (:func:`~hybrid_impedance.kernels.passivity.layers_compiled`)
        writes a row per sample; :attr:`events` and :meth:`log` make from those rows
        what the Python path's :meth:`apply` records, by the same code.
        """
        self._compiled = np.zeros(rows * _kp.LOG_WIDTH)
        return self._compiled

    def _fold(self) -> None:
        """The compiled step's rows not read yet into the events and the log."""
        c = self._compiled
        if c is None:
            return
        k = min(int(self.workspace[self._k_slot]), c.size // _kp.LOG_WIDTH)
        rows = c.reshape(-1, _kp.LOG_WIDTH)
        for i in range(self._k, k):
            r = rows[i]
            self._note(float(r[_kp.LOG_T]), r[_kp.LOG_OUT:])

    def apply(self, xdd_t: np.ndarray, phi: np.ndarray, tau_c: np.ndarray, dx: np.ndarray,
              de: np.ndarray, e: np.ndarray, f_e: np.ndarray, f_d: np.ndarray,
              dq: np.ndarray) -> float:
        """One sample: the guard's factors, the tank's α; ẍ_t, Φ and τ_c rewritten in place.

        One call of :func:`~hybrid_impedance.kernels.passivity.layers_step`; the events and
        the log are kept here.

        Args:
            xdd_t, phi: (m,) the outer law's ẍ_t and the compensator's Φ (task order).
            tau_c: (n,) a compensator's joint torque, N·m (zeros: none).
            dx, de, e, f_e, f_d: (m,) ẋ, ė, e, the measured and the desired force.
            dq: (n,) joint velocity, rad/s.

        Returns:
            α (1.0 without a tank).
        """
        T, o = self.T, self._out
        _kp.layers_step(self.tank is not None, self.guard is not None, self._tp,
                        self._gp, self._gstate, self._state, self._ring, self._D,
                        self._twiddle_view, self._weight_view, self._scale, self._per_bin,
                        self._rows, self.force, self.Md, self.Bd, self.Kd, dx, de, e,
                        f_e, f_d, xdd_t, phi, dq, tau_c, o)
        return self._note(T, o)

    def _note(self, T: float, o: np.ndarray) -> float:
        """Sample ``self._k``'s events and log row from its ``LO_*`` out (either path's).

        Args:
            T: the tank's energy before the sample's draw, J; o: (9,) the kernel's out.

        Returns:
            α.
        """
        t = self._k * self.dt
        alpha = float(o[_kp.LO_ALPHA])
        code = int(o[_kp.LO_CODE])
        if code:
            self._guard_event(t, code, float(o[_kp.LO_RMS]), int(o[_kp.LO_BIN]))
        if self.tank is not None and (alpha == 0.0) != self._empty:
            self._empty = alpha == 0.0
            self._events.append(LayerEvent(t, "tank_empty" if self._empty else "tank_refilled",
                                           {"T": T}))
        self._log.append((T, alpha, float(o[_kp.LO_P]), float(o[_kp.LO_H]),
                          float(o[_kp.LO_KF]), float(o[_kp.LO_KB]), float(o[_kp.LO_RMS])))
        self._k += 1
        return alpha

    def _guard_event(self, t: float, code: int, rms: float, b: int) -> None:
        """Log the guard's engagement (with the strongest bin's frequency) or release."""
        if code > 0:
            f = (self.k0 + b) / (self.N * self.dt)
            self._events.append(LayerEvent(t, "guard_engaged", {
                "frequency": f, "band_rms": rms, "bin_width": 1.0 / (self.N * self.dt)}))
        else:
            self._events.append(LayerEvent(t, "guard_released", {"band_rms": rms}))

    def log(self) -> LayerLog:
        """The per-sample logs so far."""
        self._fold()
        a = np.array(self._log, dtype=float).reshape(-1, 7)
        return LayerLog(*(a[:, i].copy() for i in range(7)))
