"""The compensator protocol: the correction a controller adds to its inner loop (eq 15).

One base class, :class:`Compensator`: :meth:`~Compensator.reset` at a run's start,
:meth:`~Compensator.start` at its first sample, :meth:`~Compensator.step` at every
control sample with everything the controller measured and estimated
(:class:`CompensatorInput`), returning a task acceleration Φ (m,) added to ẍ_t
and/or a joint torque added to the command (:class:`CompensatorOutput`). That is
the Python path.

A compensator may also ship a *compiled form* (:meth:`~Compensator.compiled`, a
:class:`CompiledForm`): a typed state record, its parameters and a kernel of the
one signature of :mod:`hybrid_impedance.kernels.compensators`, which the compiled
control step calls for whichever compensator is plugged in (the built-ins by
their integer kind inside the fused kernel, a plug-in's own kernel between the
outer-law and the inverse-dynamics kernels). Every built-in has both forms; its
Python :meth:`~Compensator.step` is the reference its compiled form is tested
against (:func:`python_reference` forces the Python path).

The paper's form, Φ from the target positions x_t and learning from
ε = ẍ_t − ẍ (eq 18, 20, 21), is :class:`TargetCompensator`: its step is
``update(ε)`` then ``output(x_t)``.

Sign conventions: the plant is

    M(q) q̈ + C(q, q̇) q̇ + g(q) = τ − Jᵀ w_e + d,

w_e the wrench of the tool on the environment (the environment pushes the tool
with −w_e) and d the joint-torque model error a compensator estimates; a torque
output −d̂ cancels it.
"""

from __future__ import annotations

import contextlib
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import ParameterError
from ...kernels import compensators as _kc
from ...process_env import environment

if TYPE_CHECKING:
    from ...robot import RobotModel

__all__ = ["Compensator", "CompensatorInput", "CompensatorOutput", "CompileContext",
           "CompiledForm", "contact_torque", "NoCompensator", "PATH_VARIABLE",
           "python_path_forced", "python_reference", "RehearsalData", "RehearsalOutcome",
           "StepCompensator", "TargetCompensator"]


#: Environment variable that forces every compensator onto its Python path ("python").
PATH_VARIABLE = "HIC_COMPENSATOR_PATH"


@contextlib.contextmanager
def python_reference() -> Iterator[None]:
    """Within the block (and in processes started in it), every compensator runs from Python.

    The built-ins' Python steps are the reference their compiled forms are
    tested against; this switch is how the test (and a user who doubts a
    compiled form) runs the reference. Sets :data:`PATH_VARIABLE` too, so
    sweep workers started inside the block follow it.
    """
    with environment({PATH_VARIABLE: "python"}):  # this process and those it starts
        yield


def python_path_forced() -> bool:
    """True inside :func:`python_reference` or with ``HIC_COMPENSATOR_PATH=python``."""
    return os.environ.get(PATH_VARIABLE) == "python"


@dataclass(frozen=True)
class CompileContext:
    """What a compensator's compiled form may size and parametrise itself from.

    Attributes:
        n: joints; m: task axes; dt: control period, s.
        model: the controller's model estimate (Pinocchio ``.model``/``.data``; use a
            ``data`` of your own in :attr:`CompiledForm.terms`).
        force_mask: (m,) True on force-controlled axes.
        Md, Bd, Kd: (m,) the target impedance.
    """

    n: int
    m: int
    dt: float
    model: RobotModel
    force_mask: np.ndarray
    Md: np.ndarray
    Bd: np.ndarray
    Kd: np.ndarray


@dataclass(frozen=True)
class CompiledForm:
    """A compensator's compiled form: a typed state, its parameters and its kernel.

    The kernel's signature, its inputs and its codes are those of
    :mod:`hybrid_impedance.kernels.compensators` (``step(S, hp, aux, k, dt, q, dq,
    M, h, J, w_e, ci, rec, phi, tau) -> int``).

    Attributes:
        kind: a built-in's ``KIND_*`` (dispatched inside the fused control kernel),
            or ``KIND_PLUGIN`` (``kernel`` is called between the outer-law and the
            inverse-dynamics kernels).
        state: (S,) float64, the state between samples (the kernel reads and writes it;
            laid out by a :class:`~hybrid_impedance.kernels.layout.Layout`).
        params: (P,) float64, the parameters (read only).
        aux: (A,) float64, per-sample terms only Pinocchio computes, filled by
            ``terms`` before each control kernel (empty: none).
        terms: ``terms(q (nq,), dq (n,), aux)``, Python, called once per period before
            the control kernel at the measured state; None: no such terms.
        kernel: the ``@njit`` step kernel of a ``KIND_PLUGIN`` form (None for a built-in).
    """

    kind: int
    state: np.ndarray
    params: np.ndarray
    aux: np.ndarray = field(default_factory=lambda: np.zeros(0))
    terms: Callable[[np.ndarray, np.ndarray, np.ndarray], None] | None = None
    kernel: Callable[..., Any] | None = None

    def __post_init__(self):
        for name in ("state", "params", "aux"):
            a = getattr(self, name)
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 1
                    and a.flags.c_contiguous):
                raise TypeError(f"CompiledForm.{name} must be a contiguous 1-D float64 array")
        if (self.kind == _kc.KIND_PLUGIN) != (self.kernel is not None):
            raise TypeError("CompiledForm: a kernel is given exactly for kind KIND_PLUGIN")


class Compensator(ABC):
    """One compensator: reset per run, one step per control sample, optionally compiled.

    Attributes:
        m: the task dimension it serves (None: any; the input says m).
    """

    m: int | None = None

    def reset(self, x_t0: np.ndarray) -> None:
        """Start a run with the target position x_t0 (m,) (default: nothing to reset)."""

    def start(self, inp: CompensatorInput) -> None:
        """The run's first sample, before its :meth:`step` (default: nothing to start)."""

    @abstractmethod
    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """The output for sample k, from this and earlier samples only (the Python path)."""

    def compiled(self, ctx: CompileContext) -> CompiledForm | None:
        """The compiled form for a run, called at each controller reset (after :meth:`reset`).

        None (the default): the compensator runs from Python, through :meth:`step`.
        A form's state must be the run's initial one (fresh, or the reset's).
        """
        return None

    # ---- off-line hooks: rehearsal and run-folder artifacts (every compensator may use them)
    # The runner calls them, in this order, for any compensator: rehearses() once after
    # the factory; rehearse(data) with the rehearsal run's record when it is True; the
    # run; then artifacts() for the run folder. restore(files) is artifacts()'s inverse.

    def rehearses(self) -> bool:
        """Whether this compensator learns or identifies off-line before its run.

        True asks the runner for the case's rehearsal (an uncompensated run,
        ``rehearsal.mode`` chooses which: the scored point itself, the paper's
        procedure, or another reference and seed on the same plant) and a
        call of :meth:`rehearse` before the scored run. Default False.
        """
        return False

    def rehearse(self, data: RehearsalData) -> RehearsalOutcome:
        """Learn or identify off-line from a rehearsal run's record (default: nothing).

        Called at most once, before the scored run's :meth:`reset`.

        Returns:
            the off-line stage's losses per epoch (or residuals) and, when it
            failed, a one-line message (the case then faults with no samples).
        """
        return RehearsalOutcome()

    def artifacts(self) -> dict[str, bytes]:
        """What a run folder saves for this compensator: file suffix → file contents.

        Written as ``<case>_<suffix>`` after the run (the network:
        ``weights_initial.npz``, ``weights_final.npz``). Default: nothing.
        """
        return {}

    def restore(self, files: Mapping[str, bytes]) -> None:
        """Take back what :meth:`artifacts` saved (suffix → contents): the inverse hook.

        Raises:
            ParameterError: nothing to restore for this compensator, or a file does not fit.
        """
        raise ParameterError("", f"{type(self).__name__} saves nothing to restore")

    # ---- end of the off-line hooks


#: The per-sample form's former name: every compensator is one now.
StepCompensator = Compensator


class TargetCompensator(Compensator):
    """The paper's form: Φ (m,), m/s² (rad/s² on rotational axes), from target positions.

    :meth:`step` learns from ε (m,) of the interval that just ended
    (:meth:`update`, from the second sample on), then outputs Φ for the current
    target position x_t (:meth:`output`), as the paper's controller does (eq 15–26).
    """

    #: Task dimension m.
    m: int

    @abstractmethod
    def output(self, x_t: np.ndarray) -> np.ndarray:
        """Φ (m,) for the current target position x_t (m,)."""

    def update(self, eps: np.ndarray) -> None:
        """Learn from ε (m,), the error of the last output's control interval."""

    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """update(ε) (once an interval has ended), then Φ = output(x_t).

        Raises:
            ValueError: the input has no target position x_t.
        """
        if inp.x_t is None:
            raise ValueError(f"{type(self).__name__} needs the input's x_t")
        if inp.eps is not None:
            self.update(inp.eps.copy())
        return CompensatorOutput(phi=self.output(inp.x_t.copy()))


@dataclass(frozen=True)
class RehearsalData:
    """A rehearsal run's record: what an off-line fit or identification may read.

    One row per control sample of an uncompensated run (Φ = 0, so ε = Ψ); the
    joint signals are what the controller measured (the true ones with ideal
    sensors). The runner builds it from the run's logs.

    Attributes:
        dt: control period, s.
        t: (N,) sample times, s.
        q: (N, nq) measured configuration; dq: (N, n) measured joint velocity, rad/s.
        tau: (N, n) joint torque applied over [t_k, t_k+1], N·m.
        tau_contact: (N, n) joint torque of the environment's force on the tool
            (Jᵀ F, F = −w_e), N·m: the wrist sensor's wrench mapped to the joints.
        x_t: (N, m) target positions (the double integral of ẍ_t), task frame.
        eps: (N, m) ε of each interval (eq 18, 20), m/s²; NaN where unknown.
        estimate: the controller's model of the arm (its nominal parameters), or
            None when the caller gave only logs.
        mode: ``paper`` (the scored point's own uncompensated run) or ``fair``
            (another reference and seed on the same plant).
    """

    dt: float
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_contact: np.ndarray
    x_t: np.ndarray
    eps: np.ndarray
    estimate: RobotModel | None
    mode: str = "paper"


@dataclass(frozen=True)
class RehearsalOutcome:
    """What an off-line stage reports (:meth:`Compensator.rehearse`).

    Attributes:
        losses: per epoch (or per iteration) of the fit, for the run record.
        failure: None, or one line saying why the fit failed and what to change.
    """

    losses: tuple[float, ...] = ()
    failure: str | None = None


class NoCompensator(Compensator):
    """Φ = 0: the plain hybrid impedance controller."""

    def __init__(self, m: int | None = None):
        self.m = m

    def step(self, inp: CompensatorInput) -> CompensatorOutput:
        """No correction."""
        return CompensatorOutput()

    def compiled(self, ctx: CompileContext) -> CompiledForm | None:
        """The empty compiled form (``KIND_NONE``)."""
        return CompiledForm(_kc.KIND_NONE, np.zeros(0), np.zeros(0))


@dataclass
class CompensatorInput:
    """What a compensator may read at control sample k (SI units, world axes at the tool).

    Attributes:
        t, dt: time of the sample and control period, s.
        q: (nq,) measured configuration; dq: (n,) measured joint velocity, rad/s.
        tau_prev: (n,) torque applied over the last interval, N·m (zeros at k = 0).
        w_e: (6,) measured wrench of the tool on the environment (N, N·m).
        M: (n, n) the controller's M̂(q); h: (n,) its C(q, q̇) q̇ + g(q).
        J: (6, n) tool Jacobian, LOCAL_WORLD_ALIGNED.
        J_task: (m, n) task rows J_t; Jdot_dq_task: (m,) J̇_t q̇.
        eps: (m,) ε of the interval that just ended (eq 18, 20); None at k = 0.
        x, dx, e, de, f_e, f_d, xdd_t: (m,) task signals (eq 11–14).
        force_mask: (m,) True on force-controlled axes.
        Bd, Kd, Md: (m,) target impedance.
        ddq_cmd_prev: (n,) joint acceleration the inner loop commanded over the
            last interval; None at k = 0.
        model: the controller's estimate (``.model``/``.data``: Pinocchio).
        x_t: (m,) the target position, the double integral of ẍ_t (the paper's
            network's input); the controller always gives it (None only in inputs
            made by hand).
    """

    t: float
    dt: float
    q: np.ndarray
    dq: np.ndarray
    tau_prev: np.ndarray
    w_e: np.ndarray
    M: np.ndarray
    h: np.ndarray
    J: np.ndarray
    J_task: np.ndarray
    Jdot_dq_task: np.ndarray
    eps: np.ndarray | None
    x: np.ndarray
    dx: np.ndarray
    e: np.ndarray
    de: np.ndarray
    f_e: np.ndarray
    f_d: np.ndarray
    xdd_t: np.ndarray
    force_mask: np.ndarray
    Bd: np.ndarray
    Kd: np.ndarray
    Md: np.ndarray
    ddq_cmd_prev: np.ndarray | None
    model: RobotModel
    x_t: np.ndarray | None = None


@dataclass
class CompensatorOutput:
    """A compensator's contribution at one sample.

    Attributes:
        phi: (m,) task acceleration added to ẍ_t (the paper's Φ), or None.
        tau: (n,) joint torque added to the command, N·m, or None.
    """

    phi: np.ndarray | None = None
    tau: np.ndarray | None = None


def contact_torque(inp: CompensatorInput) -> np.ndarray:
    """(n,) Jᵀ w_e: the joint torque the tool's measured contact wrench loads the arm with."""
    return inp.J.T @ inp.w_e
