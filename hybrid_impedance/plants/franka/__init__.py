"""A real arm behind the plant protocol: a Franka FR3 through libfranka (pylibfranka).

The controller keeps its own Pinocchio estimate of the FR3; this plant is the
robot. Per control sample the loop calls :meth:`FrankaPlant.sense`, which
blocks on libfranka's ``readOnce`` (the robot owns the 1 kHz clock), then the
controller, then :meth:`FrankaPlant.advance`, which checks the command against
Franka's limits and sends it with ``writeOnce``.

Gravity: the FR3's torque interface adds the robot's own gravity model to
the command, so the plant sends τ − g(q). ``gravity: auto`` (default) takes g
from libfranka's ``Model.gravity(state)``, the very model the robot adds (exact
by construction on a real arm), unless that returns zeros at the first state
(franky-sim's does: measured), when the NOMINAL Pinocchio model is used, with
one logged line saying so; ``nominal`` and ``libfranka`` choose one. The
controller's own gravity estimate ĝ stays in τ, so the arm holds still under
the controller when ĝ is right.

The command: every torque sent goes through libfranka's own shaping
(:mod:`~hybrid_impedance.plants.franka_shaping`: the hand-over blend from the
hold, an optional ``lowpassFilter``, ``limitRate`` at ``kMaxTorqueRate``);
the record keeps the controller's torque, the command before shaping and the
one sent, and which samples the rate limit changed.

Never hang: libfranka's ``connect`` is a TCP read without timeout that
holds the interpreter (no signal handler runs while it waits; measured:
a second client of franky-sim waits forever). The plant first asks the robot
for a state from a child process (:func:`probe`), waited for with a timeout
and with SIGINT/SIGTERM live, and connects only once the robot has answered.

The safety envelope (:meth:`FrankaPlant.bind_task`): collision thresholds,
a contact-force ceiling, an approach-speed bound and a workspace box, each
from the task unless set; crossing one stops the arm (exit 3, samples kept).

``mode: shadow`` holds the arm with libfranka's joint impedance (a joint
position motion) and records every torque the controller would send,
sending none: the first step on a real arm (docs/robots.md).

The wrench: an FR3 has no wrist force sensor. ``wrench: observer`` runs the
generalized-momentum observer (De Luca & Mattone 2003;
:class:`~hybrid_impedance.robot.momentum.MomentumObserver`)
on q, q̇ and the measured joint torque ``tau_J`` with the nominal model, tares
it while the arm holds still at the start posture, and maps its residual to
the tool through the tool Jacobian. ``wrench: robot`` returns Franka's own
``O_F_ext_hat_K`` moved from the stiffness frame K's origin to the tool point
(:func:`wrench_at_tool`; zero on franky-sim).

The cycle: with ``cycle: compiled`` (default) the observer, the wrench, the
envelope's checks, the shaping and Franka's limits run in two numba kernels
(:mod:`hybrid_impedance.kernels.franka`, driven by :class:`.cycle.CompiledCycle`);
``cycle: python`` is the numpy reference. :class:`.replay.ReplayDriver` stands in
for pylibfranka and replays recorded states (``FrankaPlant(..., driver=...)``):
the cycle without a robot (``benchmarks/realtime.py``, ``tests/test_franka_cycle.py``).

Faults (a lost or refused connection, a reflex, a crossed limit, SIGINT or
SIGTERM, the watchdog) stop the arm (zero torque with ``motion_finished``) and
raise :class:`~hybrid_impedance.errors.SimulationFault` (exit code 3) naming
what happened; the samples so far stay in :meth:`FrankaPlant.record`.

The plant must be closed after the run (:meth:`FrankaPlant.close`; the loop
does not know about it): :func:`run_case` does it.
"""

from __future__ import annotations

from ..franka_options import FrankaOptions
from .connection import RobotAnswer, probe, realtime_capable, resolve_urdf
from .envelope import Envelope, task_envelope
from .frames import pose_matrix, wrench_at_tool
from .plant import FrankaPlant

__all__ = ["Envelope", "FrankaOptions", "FrankaPlant", "RobotAnswer", "pose_matrix", "probe",
           "realtime_capable", "resolve_urdf", "task_envelope", "wrench_at_tool"]
