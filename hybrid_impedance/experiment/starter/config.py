"""The starter config: an inspected arm turned into a ``hic-run`` config mapping.

A start pose on a wall or a table, within reach, the tool axis into the
surface, a slide along it and a force ramp, with gains, friction and the
singularity threshold scaled to the arm; a planar arm (its tool moves in a
plane) gets one force and one impedance axis in that plane. The rules are in
docs/arms.md ("Your own arm"); every choice is also returned as a line of text.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from ...control.ik import check_path_reachable, solve_ik
from ...control.task import TaskSpace, frame_from_normal
from ...errors import ConfigError, ReachabilityError
from ...robot.model import RobotModel
from .inspection import (
    AXES,
    ERD_PREFIX,
    FRANKY_SIM_PREFIX,
    ArmInspection,
    inspect_arm,
    random_configurations,
)

__all__ = ["FRICTION_EFFORT_FRACTION", "OMEGA_N", "PAPER_FRICTION", "SMOOTHING", "StarterConfig",
           "Surface", "friction_of", "starter_config"]


Surface = Literal["wall", "table"]
Plant = Literal["own", "franka"]

#: The FR3's posture when franky-sim starts (``franky_sim.constants.DEFAULT_INITIAL_JOINT_POS``
#: of franky-sim 1.0.4; tests/test_starter_franka.py checks it against the installed one), rad.
FRANKY_SIM_HOME = (0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785)
#: How far beyond ``fr3_hand_tcp`` the FR3 hand's finger pads touch a surface the tool
#: presses into, m (measured on franky-sim: the pads touch a table at z = 0.44 m with the
#: TCP at 0.4489 m, docs/robots.md): the simulated surface goes this far behind the
#: config's, so that contact is made at the config's surface.
FR3_PAD_BEYOND_TCP = 0.01
#: The franka plant section hic-init writes (docs/robots.md: libfranka on loopback, the
#: momentum observer on tau_J; a gain of 200/s is a 5 ms lag, the one configs/fr3_wall.yaml
#: uses on franky-sim; lower it on a real arm, docs/robots.md).
FRANKA_PLANT: dict[str, Any] = {
    "engine": "franka",
    "franka": {"host": "127.0.0.1", "realtime": "ignore", "wrench": "observer",
               "observer_gain": 200.0}}

#: The paper's levels (N·m·s/rad and N·m) and smoothing (rad/s); see friction_of.
PAPER_FRICTION, FRICTION_EFFORT_FRACTION, SMOOTHING = 2.0, 0.05, 0.01
#: Natural frequency of every impedance axis, rad/s (the paper's 250 N/m on 2.5 kg).
OMEGA_N = 10.0
#: A redundant planar arm's null-space posture stiffness per N·m of joint friction, 1/rad
#: (the Panda's 50 N·m/rad on 2 N·m, docs/arms.md).
NULLSPACE_FRICTION_RATIO = 25.0


@dataclass
class StarterConfig:
    """A starter experiment: the ``hic-run`` config mapping and why it is so.

    Attributes:
        config: the config (YAML-ready plain values).
        notes: one line per choice, for the user.
        inspection: what the arm is.
    """

    config: dict
    notes: list[str]
    inspection: ArmInspection
    sigma_min: float = field(default=float("nan"))

    def yaml(self) -> str:
        """The config as YAML, with the notes as a header comment."""
        import yaml

        head = "".join(f"# {line}\n" for line in
                       [f"hic-init starter for {self.inspection.path.name} (docs/arms.md, "
                        "'Your own arm')", *self.notes])
        return head + yaml.safe_dump(self.config, sort_keys=False)


def friction_of(effort: np.ndarray) -> np.ndarray:
    """Viscous (N·m·s/rad) = Coulomb (N·m) level per joint.

    The paper's 2, or 5 % of the joint's torque limit where that is less.
    """
    e = np.where(np.isfinite(effort), effort, np.inf)
    return np.minimum(PAPER_FRICTION, FRICTION_EFFORT_FRACTION * e)


def _surface(kind: Surface) -> tuple[np.ndarray, np.ndarray]:
    """(outward normal, slide directions) in world: a wall ahead (+x) or a table below."""
    if kind == "wall":
        return np.array([-1.0, 0, 0]), np.array([[0, 0, 1.0], [0, 0, -1], [0, 1, 0], [0, -1, 0]])
    if kind == "table":
        return np.array([0, 0, 1.0]), np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    raise ConfigError("--surface", f"must be wall or table, got '{kind}'")


def _planar_slides(ins: ArmInspection, surface: Surface, normal: np.ndarray,
                   slides: np.ndarray) -> np.ndarray:
    """The two slide directions of a planar arm: along the surface, in the tool's plane.

    Ordered as ``slides`` prefers them (up before down on a wall, out before in
    on a table).

    Raises:
        ConfigError: the surface's normal is not in the tool's plane (the tool
            could neither press on it nor slide along it in the plane).
    """
    n_p = ins.plane_normal
    assert n_p is not None
    if abs(float(normal @ n_p)) > 1e-6:
        other: Surface = "table" if surface == "wall" else "wall"
        plane = np.round(n_p, 3).tolist()
        raise ConfigError("--surface", f"the tool of {ins.path.name} moves in the plane with "
                          f"normal {plane}, and a {surface} (outward normal {normal.tolist()}) "
                          "is not at right angles to that plane: the tool could not press on "
                          f"it; try --surface {other}"
                          if abs(float(_surface(other)[0] @ n_p)) <= 1e-6 else
                          f"the tool of {ins.path.name} moves in the plane with normal "
                          f"{plane}, which contains neither a wall's normal (-x) nor a "
                          "table's (+z): hic-init cannot place a surface for it")
    d = np.cross(n_p, normal)
    d /= np.linalg.norm(d)
    d[np.abs(d) < 1e-12] = 0.0
    pref = next(float(s @ d) for s in slides if abs(float(s @ d)) > 1e-6)
    return (np.array([d, -d]) if pref > 0 else np.array([-d, d])) + 0.0  # no -0.0


def _align(R: np.ndarray, a_local: np.ndarray, target: np.ndarray) -> np.ndarray:
    """R turned by the smallest rotation that takes its axis R a_local onto target."""
    a = R @ a_local
    axis = np.cross(a, target)
    s, c = np.linalg.norm(axis), float(a @ target)
    if s < 1e-12:
        return R if c > 0 else pin.exp3(np.pi * _perp(a)) @ R
    return pin.exp3(axis / s * np.arctan2(s, c)) @ R


def _perp(a: np.ndarray) -> np.ndarray:
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    p = np.cross(a, e)
    return p / np.linalg.norm(p)


def _task_axes(n: int, J6: np.ndarray, planar: bool = False) -> tuple[list[str], list[str]]:
    """(force axes, impedance axes) for an arm: the first of :func:`_task_axes_ranked`."""
    return _task_axes_ranked(n, J6, planar)[0]


def _task_axes_ranked(n: int, J6: np.ndarray,
                      planar: bool = False) -> list[tuple[list[str], list[str]]]:
    """Every admissible (force axes, impedance axes) for an arm, best conditioned first.

    z by force; x y z and as many rotations as the arm has joints beyond 3,
    ranked by the smallest singular value of their rows of J6 (the
    task-frame Jacobian, 6 × n, at the searched posture); a planar arm x
    alone (the task x axis is the slide, in the tool's plane). An arm with 4
    or 5 joints has three choices of its one or two rotations: which ones it really has
    depends on the posture (a yaw-pitch-pitch-pitch-roll arm pointing
    straight down can turn about the vertical and about the horizontal
    axis across its own plane, not about the one in it), so the caller tries
    them in this order at the aligned start pose.
    """
    if planar:
        return [(["z"], ["x"])]
    if n >= 6:
        return [(["z"], ["x", "y", "rx", "ry", "rz"])]
    if n <= 3:
        return [(["z"], ["x", "y"][: max(1, n - 1)])]
    from itertools import combinations

    rows = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
    scored: list[tuple[float, int, tuple[str, ...]]] = []
    for rot in combinations(("rx", "ry", "rz"), n - 3):
        s = np.linalg.svd(J6[[0, 1, 2] + [rows[r] for r in rot]], compute_uv=False)[-1]
        scored.append((-s, len(scored), rot))  # stable: ties keep the combinations' order
    return [(["z"], ["x", "y", *rot]) for _, _, rot in sorted(scored)]


def _start_posture(robot, ins: ArmInspection, surface: Surface, into: np.ndarray,
                   candidates: int, seed: int, tool_frame: str) -> np.ndarray:
    """The best conditioned random posture with the tool axis into the surface, in reach.

    Raises:
        ReachabilityError: none of ``candidates`` postures qualifies.
    """
    n, a_loc = robot.n, ins.approach_local
    # the singular value that can vanish: the last of the tool's reachable directions
    rank = 2 if ins.plane_normal is not None else min(n, 6 if n >= 6 else 3)
    lo, hi = ins.lower, ins.upper
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    rng = np.random.default_rng(seed + 1)
    best, best_score = None, -np.inf
    for a in random_configurations(robot, lo, hi, candidates, rng):
        q = robot.configuration(a)
        T = robot.tool_pose(q)
        if float((T.rotation @ a_loc) @ into) < np.cos(np.radians(25)):
            continue
        rel = T.translation - ins.shoulder
        dist = float(np.linalg.norm(rel))
        if not 0.4 * ins.reach <= dist <= 0.75 * ins.reach:
            continue
        if surface == "wall" and rel[0] < 0.3 * ins.reach:
            continue
        if surface == "table" and (rel[2] > -0.05 * ins.reach or np.hypot(*rel[:2])
                                   < 0.3 * ins.reach):
            continue
        fin = np.isfinite(span)
        margin = float(np.min(np.minimum(a - lo, hi - a)[fin] / span[fin])) if fin.any() else 0.5
        if margin < 0.08:
            continue
        J = robot.tool_jacobian(q)
        s = np.linalg.svd(J[:3] if n < 6 else J, compute_uv=False)[rank - 1]
        score = s / ins.reach - 0.5 * abs(rel[1]) / ins.reach + 0.2 * margin
        if score > best_score:
            best, best_score = a, score
    if best is None:
        raise ReachabilityError(
            f"hic-init: no posture of {candidates} searched puts the tool's {ins.approach} axis "
            f"(robot.tool_frame '{tool_frame}') into a {surface} within 25° and "
            "0.4-0.75 of the reach; try the other surface or another tool frame")
    return best


def _slide_any(robot, normal: np.ndarray, slides: np.ndarray, p0: np.ndarray, R0: np.ndarray,
               best: np.ndarray, ranked: list[tuple[list[str], list[str]]], duration: float,
               L: float, surface: Surface):
    """:func:`_slide` with the first choice of task axes (of ``ranked``) that has a slide.

    An arm with fewer than 6 joints may have, at the start pose aligned with
    the surface, other rotations than at the searched posture (see
    :func:`_task_axes_ranked`): the next choice is tried when no slide is
    reachable with one. The first choice is the only one tried on an arm
    where it works, so those configs are as before.

    Returns:
        (direction, task, q0, σ_min, R_start, (force axes, impedance axes)).

    Raises:
        ReachabilityError: no choice of axes has a reachable slide (the first
            choice's message).
    """
    errors: list[ReachabilityError] = []
    for axes in ranked:
        try:
            return (*_slide(robot, normal, slides, p0, R0, best, axes, duration, L, surface),
                    axes)
        except ReachabilityError as e:
            errors.append(e)
    raise errors[0]


def _slide(robot, normal: np.ndarray, slides: np.ndarray, p0: np.ndarray, R0: np.ndarray,
           best: np.ndarray, axes: tuple[list[str], list[str]], duration: float, L: float,
           surface: Surface):
    """(direction, task, q0, σ_min, R_start): the reachable slide of length L best conditioned.

    IK on every axis except, for arms with fewer than 6 joints, the ones left free.

    Raises:
        ReachabilityError: no slide direction is reachable along its whole path.
    """
    fa, ia = axes
    chosen = None
    for d in slides:
        task = TaskSpace(frame_from_normal(normal, d), p0, tuple(fa), tuple(ia))
        try:
            q0 = solve_ik(robot, task, p0, R0, best, what="the start pose")
            T0 = robot.tool_pose(q0)
            R_start = R0 if robot.n >= 6 else T0.rotation
            t = np.linspace(0.0, duration, 61)
            s_ = 0.5 * (1 - np.cos(np.pi * t / duration))
            p = p0 + s_[:, None] * L * d
            check_path_reachable(robot, task, p, np.tile(R_start, (len(t), 1, 1)), q0,
                                 samples=30)
        except ReachabilityError:
            continue
        # conditioning along the path (IK continuation)
        sig, qk = [], q0
        for pk in p[::6]:
            qk = solve_ik(robot, task, pk, R_start, qk)
            sig.append(np.linalg.svd(task.project(robot.tool_jacobian(qk)),
                                     compute_uv=False)[-1])
        if chosen is None or min(sig) > chosen[3]:
            chosen = (d, task, q0, float(min(sig)), R_start)
    if chosen is None:
        raise ReachabilityError(f"hic-init: the {surface} start {np.round(p0, 3).tolist()} m is "
                                f"reachable but no {L * 1e3:.0f} mm slide along it is")
    return chosen


def _home_slide(robot, normal: np.ndarray, slides: np.ndarray, R0: np.ndarray,
                home: np.ndarray, axes: tuple[list[str], list[str]], duration: float, L: float,
                surface: Surface):
    """(direction, task, q0, σ_min, R_start): the best conditioned slide centred on the home TCP.

    The start is half a slide before the tool's position at ``home`` (the
    posture the robot is in when it is switched on: franky-sim's initial
    posture), so the approach move from there is short and the slide
    symmetric about it; the start posture is IK seeded with ``home``.

    Raises:
        ReachabilityError: no direction is reachable along its whole path.
    """
    p_home = robot.tool_pose(robot.configuration(home)).translation
    chosen = None
    for d in slides:
        try:
            c = _slide(robot, normal, d[None], p_home - 0.5 * L * d, R0, home, axes,
                       duration, L, surface)
        except ReachabilityError:
            continue
        if chosen is None or c[3] > chosen[3]:
            chosen = c
    if chosen is None:
        raise ReachabilityError(f"hic-init: no {L * 1e3:.0f} mm slide along the {surface} "
                                f"through the home TCP {np.round(p_home, 3).tolist()} m is "
                                "reachable from the home posture")
    return chosen


def _speed_factor(robot, ins: ArmInspection, task: TaskSpace, q0, p0, d, R_start,
                  L: float, duration: float) -> float:
    """The factor that keeps the joints' peak speed along the slide within 30 % of their limits.

    A cycloid peaks at 2 L / T, so the peak joint speed is max |dq/ds| · 2 / T
    (below 1: shorten the slide by it).
    """
    qs, qk = [robot.angles(q0)], q0
    ss = np.linspace(0.0, 1.0, 11)
    for sk in ss[1:]:
        qk = solve_ik(robot, task, p0 + sk * L * d, R_start, qk)
        qs.append(robot.angles(qk))
    dq_ds = np.max(np.abs(np.diff(np.array(qs), axis=0)), axis=0) / (ss[1] - ss[0])
    peak = dq_ds * 2.0 / duration
    shrink = float(np.min(np.where(peak > 0, 0.3 * ins.velocity / np.maximum(peak, 1e-12),
                                   np.inf)))
    return shrink


def _force_ramp(robot, ins: ArmInspection, normal: np.ndarray, q0) -> tuple[float, float, float]:
    """(f_start, f_end, capacity) N: well within the weakest joint's torque after gravity.

    Raises:
        ReachabilityError: gravity alone already exceeds a joint's effort limit.
    """
    g = pin.computeGeneralizedGravity(robot.model, robot.data, q0)
    Jn = np.abs(normal @ robot.tool_jacobian(q0)[:3])
    cap = np.where(Jn > 1e-9, (ins.effort - np.abs(g)) / np.maximum(Jn, 1e-9), np.inf)
    f_cap = float(np.min(cap))
    f_end = float(min(10.0, 0.2 * f_cap)) if np.isfinite(f_cap) else 10.0
    f_end = round(f_end, 2) if f_end < 10 else 10.0
    if not f_end > 0:
        raise ReachabilityError(f"hic-init: at the start the arm's gravity torque already "
                                f"exceeds a joint's effort limit (force capacity {f_cap:.3g} N)")
    return round(0.1 * f_end, 3), f_end, f_cap


def starter_config(urdf: str, tool_frame: str, surface: Surface, *, lock: Sequence[str] = (),
                   seed: int = 0, candidates: int = 3000, duration: float = 3.0,
                   name: str | None = None, plant: Plant = "own") -> StarterConfig:
    """A ``hic-run`` config for a new arm (see the module docstring and docs/arms.md).

    Args:
        urdf: a URDF path or an example-robot-data relative path.
        tool_frame: the tool frame.
        surface: ``wall`` (a vertical plane ahead of the arm, normal −x) or
            ``table`` (a horizontal plane below the tool, normal +z).
        lock: joints held fixed (grippers, fingers).
        seed: of the random postures searched.
        candidates: how many postures are searched for the start.
        duration: of the run, s.
        plant: ``own`` (the simulated plants) or ``franka`` (a Franka FR3 through
            libfranka, franky-sim or a real arm: the plant section of
            :data:`FRANKA_PLANT`, the slide centred on the tool at the robot's
            home posture :data:`FRANKY_SIM_HOME` instead of a searched posture,
            and an observer-based case; docs/arms.md, "Your own arm").

    Raises:
        ReachabilityError: no posture puts the tool axis into the surface.
        ConfigError: a planar arm whose plane the surface does not cross at
            right angles; ``plant`` franka on an arm that is not 7-jointed.
    """
    robot, ins = inspect_arm(urdf, tool_frame, lock=lock, seed=seed)
    n, notes = robot.n, list[str]()
    _check_plant(plant, n, ins)
    normal, slides = _surface(surface)
    planar = ins.plane_normal is not None
    if planar:
        slides = _planar_slides(ins, surface, normal, slides)
    home = np.asarray(FRANKY_SIM_HOME, float)
    best = home if plant == "franka" else \
        _start_posture(robot, ins, surface, -normal, candidates, seed, tool_frame)
    sl = _plan_slide(robot, ins, surface, normal, slides, best, home, plant == "franka",
                     planar, duration, notes)
    fa, ia, d, q0, sig_min, R_start, L = sl.fa, sl.ia, sl.d, sl.q0, sl.sig_min, sl.R_start, sl.L
    p0 = robot.tool_pose(q0).translation.copy()
    if plant == "franka":
        notes += _franka_notes(robot.angles(q0), home, p0, normal, ins)
    notes.append(f"{surface} through {np.round(p0, 4).tolist()} m, outward normal "
                 f"{normal.tolist()}; tool {ins.approach} axis into it (the axis from the last "
                 "joint to the tool origin)")
    where = "the slide centred on the tool at the home posture" if plant == "franka" else \
        f"best conditioned of {candidates} random postures"
    notes.append(f"start {np.linalg.norm(p0 - ins.shoulder):.3g} m from the shoulder (reach "
                 f"{ins.reach:.3g} m), {where}; slide "
                 f"{L * 1e3:.0f} mm along {d.tolist()} (0.15 × reach at most) in {duration:g} s")
    notes.append(_task_note(fa, ia, n, ins.plane_normal))
    axes, fr, force, thr = _gains(robot, ins, normal, q0, fa, ia, planar, sig_min, notes)
    config = _mapping(ins, tool_frame, lock, name, surface, duration, fr,
                      p0, normal, d, L, R_start, robot.angles(q0), axes,
                      force, thr)
    if plant == "franka":
        config["plant"] = {"engine": FRANKA_PLANT["engine"],
                           "franka": dict(FRANKA_PLANT["franka"])}
        # the observer-based compensator reads the same joint residual as the wrench
        config["cases"]["momentum_observer"] = {"compensator": {"type": "momentum_observer"}}
    return StarterConfig(config, notes, ins, sig_min)


@dataclass(frozen=True)
class _Slide:
    """The slide a starter config runs: task axes, direction, start posture, its bounds."""

    fa: list[str]  # force axes ("x", "y", "z", "rx", ...)
    ia: list[str]  # impedance axes
    d: np.ndarray  # (3,) slide direction, world frame
    q0: np.ndarray  # start configuration
    sig_min: float  # smallest σ_min of the task Jacobian along the path
    R_start: np.ndarray  # (3, 3) tool orientation at the start, world frame
    L: float  # slide length, m


def _plan_slide(robot: RobotModel, ins: ArmInspection, surface: Surface, normal: np.ndarray,
                slides: np.ndarray, best: np.ndarray, home: np.ndarray, franka: bool, planar: bool,
                duration: float, notes: list[str]) -> _Slide:
    """The task's axes and the slide from the start posture (docs/arms.md), with notes.

    A franka plant slides through the home TCP (:func:`_home_slide`); the own plants
    take the first ranked axes whose slide is reachable (:func:`_slide_any`); the slide
    is shortened where the joints' peak speed would pass 30 % of their limits.
    """
    T = robot.tool_pose(robot.configuration(best))
    R0 = _align(T.rotation, ins.approach_local, -normal)
    p0 = T.translation.copy()
    R_wt = frame_from_normal(normal, slides[0])
    J = robot.tool_jacobian(robot.configuration(best))
    ranked = _task_axes_ranked(robot.n, np.vstack([R_wt.T @ J[:3], R_wt.T @ J[3:]]), planar)
    L = 0.15 * ins.reach
    if franka:
        fa, ia = ranked[0]
        d, task, q0, sig_min, R_start = _home_slide(robot, normal, slides, R0, home, (fa, ia),
                                                    duration, L, surface)
    else:
        d, task, q0, sig_min, R_start, (fa, ia) = _slide_any(robot, normal, slides, p0, R0,
                                                             best, ranked, duration, L, surface)
        if (fa, ia) != ranked[0]:
            notes.append(f"rotations {ia[2:]} controlled: at the start pose aligned with the "
                         f"{surface} the arm cannot hold {ranked[0][1][2:]} (docs/arms.md)")
    if franka:  # the start is half a slide from the home TCP (own: p0 is it)
        p0 = robot.tool_pose(q0).translation.copy()
    shrink = _speed_factor(robot, ins, task, q0, p0, d, R_start, L, duration)
    if shrink < 1.0:
        L *= shrink
        notes.append(f"slide shortened to {L * 1e3:.0f} mm: the joints' peak speed stays "
                     "within 30 % of their URDF velocity limits")
        if franka:  # centred on the home TCP again
            p_home = robot.tool_pose(robot.configuration(home)).translation
            q0 = solve_ik(robot, task, p_home - 0.5 * L * d, R_start, home,
                          what="the start pose")
    return _Slide(fa, ia, d, q0, sig_min, R_start, L)


def _task_note(fa: list[str], ia: list[str], n: int, n_p: np.ndarray | None) -> str:
    """The note on the task's axes (a planar arm's plane, the rotations left free)."""
    if n_p is not None:
        return (f"task: force on {fa}, impedance on {ia} (planar arm, {n} joints: the "
                f"tool moves in the plane with normal {np.round(n_p, 3).tolist()}; the "
                "slide is in it, the axis out of it and the rotations are left free)")
    return (f"task: force on {fa}, impedance on {ia}" +
            ("" if n >= 6 else f" ({n} joints: the rotations left free are not "
             "controlled)"))


def _check_plant(plant: str, n: int, ins: ArmInspection) -> None:
    """Refuse a plant other than own/franka, and franka on an arm that is not 7-jointed."""
    if plant not in ("own", "franka"):
        raise ConfigError("--plant", f"must be own or franka, got '{plant}'")
    if plant == "franka" and n != 7:
        raise ConfigError("--plant", f"the franka plant drives a Franka FR3 (7 joints); "
                          f"{ins.path.name} has {n} moving joints"
                          + (" (lock its fingers: --lock)" if n > 7 else ""))


def _franka_notes(q_start: np.ndarray, home: np.ndarray, p0: np.ndarray, normal: np.ndarray,
                  ins: ArmInspection) -> list[str]:
    """The notes of a franka plant's config: the start posture, how to start franky-sim."""
    out: list[str] = []
    point = p0 - FR3_PAD_BEYOND_TCP * normal
    far = np.abs(q_start - home)
    j = int(np.argmax(far))
    out.append(f"start posture: IK from the FR3's home {list(FRANKY_SIM_HOME)} rad "
                 f"(franky-sim's initial posture), at most {far[j]:.3f} rad from it"
                 + (": the plant's approach move from home is short" if far[j] <= 0.5 else
                    f" ({ins.joint_names[j]}): the plant's approach move (in joint space, at "
                    "plant.franka.move_speed) turns the hand; check its path is clear"))
    out.append("plant: franka (libfranka on 127.0.0.1, the momentum observer on tau_J at "
                 "200/s); start franky-sim with this surface first: python -m "
                 "hybrid_impedance.cli.franka_sim --point "
                 + " ".join(f"{v:.4g}" for v in point) + " --normal "
                 + " ".join(f"{v:g}" for v in normal + 0.0)
                 + f" (the finger pads touch {FR3_PAD_BEYOND_TCP * 1e3:g} mm beyond the TCP)")
    return out


def _gains(robot: RobotModel, ins: ArmInspection, normal: np.ndarray, q0: np.ndarray,
           fa: list[str], ia: list[str], planar: bool, sig_min: float, notes: list[str]
           ) -> tuple[dict, np.ndarray, tuple[float, float], float]:
    """(the task's axes and gains, friction, force ramp, singularity threshold), with notes.

    The paper's 10 rad/s natural frequency on every axis, friction from the efforts, the
    force the weakest joint can push, and a null-space impedance for a planar arm's
    joints beyond the task's axes (docs/arms.md); each choice appended to ``notes``.
    """
    n = robot.n
    # gains: the paper's 10 rad/s natural frequency on every axis
    Md_t = float(np.clip(0.15 * ins.mass, 0.25, 2.5))
    ell = 0.25 * ins.reach
    Md_r = Md_t * ell * ell
    Md = [Md_t if a in AXES else Md_r for a in [*fa, *ia]]
    Kd = [OMEGA_N ** 2 * v for v in Md]
    notes.append(f"impedance: M_d = {Md_t:.3g} kg (0.15 × moving mass, within 0.25-2.5 kg), "
                 f"{Md_r:.3g} kg·m² on rotations (× (0.25 × reach)²), K_d for 10 rad/s, "
                 "critically damped")
    fr = friction_of(ins.effort)
    notes.append(f"friction (plant only): viscous = Coulomb = {np.round(fr, 3).tolist()} "
                 f"(min(2, 0.05 × effort)), smoothing {SMOOTHING} rad/s, integrated "
                 "implicitly (simulation.integrator: imex)")
    f_start, f_end, f_cap = _force_ramp(robot, ins, normal, q0)
    notes.append(f"force: {f_start:g} → {f_end:g} N (the paper's 10 N, or 0.2 × the "
                 f"{f_cap:.3g} N the weakest joint can push after gravity; a 10 % preload "
                 "so the tool starts pressing)")
    thr = round(0.06 * ins.reach, 4)
    if thr > 0.5 * sig_min:
        thr = round(0.5 * sig_min, 4)
    notes.append(f"singularity threshold {thr:g} (0.06 × reach, at most half the smallest "
                 f"σ_min {sig_min:.3g} along the path)")
    axes: dict = dict(force_axes=fa, impedance_axes=ia, Md=Md, Kd=Kd)
    if planar and n > len(fa) + len(ia):
        K_ns = round(float(NULLSPACE_FRICTION_RATIO * np.max(fr)), 3)
        axes["nullspace"] = {"stiffness": K_ns, "damping": round(K_ns / 5, 3)}
        r_ns = NULLSPACE_FRICTION_RATIO
        notes.append(f"null-space posture impedance towards the start posture: K = {K_ns:g} "
                     f"N·m/rad ({r_ns:g} × the largest friction level: friction holds a "
                     f"posture error of at most {1 / r_ns:g} rad), "
                     f"B = K/5, for the {n - len(fa) - len(ia)} joint(s) beyond the task's axes")
    return axes, fr, (f_start, f_end), thr


def _mapping(ins: ArmInspection, tool_frame: str, lock: Sequence[str], name: str | None,
             surface: Surface, duration: float, fr: np.ndarray, p0: np.ndarray,
             normal: np.ndarray, d: np.ndarray, L: float, R_start: np.ndarray,
             seed_angles: np.ndarray, axes: dict, force: tuple[float, float],
             thr: float) -> dict:
    """The config mapping of the choices made (plain values, rounded to 1e-6)."""
    rpy = pin.rpy.matrixToRpy(R_start).tolist()
    p_end = (p0 + L * d).tolist()
    r = lambda v: [round(float(x), 6) for x in v]  # noqa: E731
    # a file as its absolute path: the config resolves a relative one against its own folder
    erd = ins.urdf.startswith(ERD_PREFIX)
    keep = erd or ins.urdf.startswith(FRANKY_SIM_PREFIX)  # a URI, resolved when it is loaded
    robot_cfg: dict = {"urdf": ins.urdf if keep else str(ins.path), "tool_frame": tool_frame}
    if erd:
        robot_cfg["package_dirs"] = ["example-robot-data"]
    if lock:
        robot_cfg["locked_joints"] = list(lock)
    robot_cfg["friction"] = {"viscous": r(fr), "coulomb": r(fr),
                             "smoothing_velocity": SMOOTHING}
    return {
        "name": name or f"{ins.path.stem}_{surface}",
        "robot": robot_cfg,
        "estimate": {"mass_scale": 1.2, "com_scale": 1.2, "inertia_scale": 1.2},
        "wall": {"point": r(p0), "normal": r(normal), "tangent": r(d),
                 "Ke1": 10000.0, "Ke2": 10000.0, "Be": 100.0},
        "task": {"force_axes": axes["force_axes"], "impedance_axes": axes["impedance_axes"],
                 "Md": r(axes["Md"]), "Kd": r(axes["Kd"]), "Bd": "critical",
                 "start": {"position": r(p0), "rpy": r(rpy)},
                 "seed_posture": r(seed_angles),
                 "motion": {"end": {"position": r(p_end), "rpy": r(rpy)},
                            "duration": float(duration), "profile": "cycloidal"},
                 "force": {"start": force[0], "end": force[1], "duration": float(duration),
                           "profile": "cycloidal"},
                 **({"nullspace": axes["nullspace"]} if "nullspace" in axes else {}),
                 "singularity": {"sigma_threshold": thr, "max_damping": thr}},
        "simulation": {"duration": float(duration), "control_period": 0.001,
                       "integrator": "imex"},
        "compensator": {"type": "none"},
        "cases": {"without_nn": {},
                  "with_nn": {"compensator": {"type": "nn", "hidden": 10, "eta": 0.08,
                                              "alpha": 0.8, "init": {"method": "offline",
                                                                     "epochs": 20,
                                                                     "seed": 0}}}},
    }
