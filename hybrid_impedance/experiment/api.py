"""The API's experiment: an arm pressing on a surface, given as Python objects.

:class:`ContactExperiment` takes the documented keywords (a loaded arm, an
environment, a :class:`~hybrid_impedance.spec.HybridTask`, references, ...)
and assembles from them the one schema type, a
:class:`~hybrid_impedance.spec.Case`, which validates them; the builder and
the saved config read only that case. docs/api.md has a complete example.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, cast

import numpy as np

from ..control.compensators import NoCompensator
from ..errors import ConfigError
from ..plants import MujocoOptions, Plant
from ..plants.environments import Environment, KelvinVoigtWall, MillsLockhorstWall
from ..robot.model import Friction, RobotModel
from ..simulation.limits import Limits
from ..simulation.loop import SimulationResult
from ..simulation.sensors import SensorSpec
from ..spec import (
    Case,
    Experiment,
    HybridTask,
    NeuralNetwork,
    NoCompensation,
    Perturbation,
    PlantChoice,
    Robot,
    Simulation,
    Task,
    Wall,
)
from ..spec.references import ForceReference, Hold, Line, Motion, Pose, PoseReference, Ramp, Start
from .run import (
    CaseRun,
    CompensatorChoice,
    ExperimentRun,
    Scenario,
    build_scenario,
    run_scenario,
)

Vector = Sequence[float] | np.ndarray


def _plain(v):
    """A YAML-friendly float or list of floats."""
    a = np.asarray(v, dtype=float)
    return float(a) if a.ndim == 0 else a.tolist()


_PLANE_WALLS = (MillsLockhorstWall, KelvinVoigtWall)


def _wall_spec(w: Environment, tangent) -> Wall | Environment:
    """The ``wall`` section of a plane wall object; any other environment as it is."""
    if type(w) is MillsLockhorstWall:
        return Wall(point=_plain(w.point), normal=_plain(w.normal), tangent=tangent,
                    Ke1=float(w.Ke1), Ke2=float(w.Ke2), Be=float(w.Be))
    if type(w) is KelvinVoigtWall:
        return Wall(model="kelvin_voigt", point=_plain(w.point), normal=_plain(w.normal),
                    tangent=tangent, K=float(w.K), B=float(w.B),
                    contact_offset=float(w.offset), friction=float(w.friction))
    return w


@dataclass(frozen=True, eq=False)
class ContactExperiment:
    """An arm pressing on a surface under hybrid impedance control, as plain values.

    Attributes:
        robot: the true arm (the plant).
        wall: what the tool touches (the task frame is attached to it unless
            ``task.frame`` is given).
        task: axes, gains, posture impedance, singularity damping.
        start: start pose of the tool, solved by IK from ``seed_posture``.
        seed_posture: (n,) joint seed for the IK (picks the branch).
        duration: simulated time, s.
        motion: pose reference (default: hold the start pose).
        force: desired force on the force axes (default: zero).
        estimate: the controller's model: a :class:`Perturbation` of the
            plant or any :class:`RobotModel` with the same joints.
        friction: the plant's joint friction (the controller does not know it).
        control_period: s.
        integration_step: s, a whole fraction of the period (default: the period).
        integrator: ``rk4`` or ``euler``.
        torque_limit: ``none``, ``saturate`` (clip the command at the torque
            limit and count) or ``stop`` (a ``torque_limit`` fault).
        limits: the bounds checked every control cycle (:class:`Limits`).
        eps_tolerance: threshold of the ε settling-time metric, m/s².
        start_on_wall: require the start pose to lie on the surface (within 1 µm).
        standoff: start the tool this far (m) in front of ``start`` along the
            wall's outward normal (``start`` itself lies on the wall).
        check_reachable: refuse a pose reference that leaves the workspace (IK
            at 20 points of it); off to study what happens beyond reach.
        name: run-folder name.
        plant: the physics engine of the true arm: ``"pinocchio"`` (ours),
            ``"mujoco"``, or a callable ``(robot, friction, wall,
            control_period) -> Plant`` building your own
            (:class:`~hybrid_impedance.plants.Plant`; docs/api.md).
        mujoco: the MuJoCo plant's options (``plant="mujoco"`` only).
        sensors: encoders, wrist F/T sensor, delay and the estimator of ε's
            acceleration between the plant and the controller
            (:class:`~hybrid_impedance.simulation.sensors.SensorSpec`; default: ideal).
    """

    robot: RobotModel
    wall: Environment
    task: HybridTask
    start: Pose
    seed_posture: Vector
    duration: float
    motion: PoseReference = field(default_factory=Hold)
    force: ForceReference | None = None
    estimate: Perturbation | RobotModel = field(default_factory=Perturbation)
    friction: Friction | None = None
    control_period: float = 1e-3
    integration_step: float | None = None
    integrator: Literal["rk4", "euler", "imex"] = "rk4"
    torque_limit: Literal["none", "saturate", "stop"] = "none"
    limits: Limits = field(default_factory=Limits)
    eps_tolerance: float = 0.1
    start_on_wall: bool = True
    standoff: float = 0.0
    check_reachable: bool = True
    name: str = "experiment"
    plant: Literal["pinocchio", "mujoco"] | Callable[..., Plant] = "pinocchio"
    mujoco: MujocoOptions = field(default_factory=MujocoOptions)
    sensors: SensorSpec = field(default_factory=SensorSpec)

    def __post_init__(self):
        """Refuse wrong argument types here, naming the argument, not later at ``run()``."""
        for key, kinds in (("robot", (RobotModel,)), ("wall", (Environment,)),
                           ("task", (HybridTask,)), ("start", (Pose,)),
                           ("estimate", (Perturbation, RobotModel)), ("limits", (Limits,))):
            if not isinstance(getattr(self, key), kinds):
                names = " or ".join(k.__name__ for k in kinds)
                raise ConfigError(key, f"needs a {names}, got {getattr(self, key)!r}")
        if self.friction is not None and not isinstance(self.friction, Friction):
            raise ConfigError("friction", f"needs a Friction or None, got {self.friction!r}")
        if not isinstance(self.motion, PoseReference):
            raise ConfigError("motion", f"needs a pose reference (Line, Hold or an object "
                              f"with sample()), got {self.motion!r}")
        if self.force is not None and not isinstance(self.force, ForceReference):
            raise ConfigError("force", f"needs a force reference (Ramp or an object with "
                              f"sample()) or None, got {self.force!r}")

    # ---- the schema

    def case(self, *, yaml_form: bool = False) -> Case:
        """This experiment as the schema's :class:`Case` (validated; cached).

        ``yaml_form``: a held pose becomes a line to itself, the form a config file has.
        """
        cached = self.__dict__.get("_case")
        if cached is None:
            cached = self._assemble(self.motion)
            object.__setattr__(self, "_case", cached)
        if yaml_form and isinstance(self.motion, Hold) and type(self.wall) in _PLANE_WALLS:
            plane = cast(MillsLockhorstWall | KelvinVoigtWall, self.wall)
            p_held = np.asarray(self.start.position, float) + float(self.standoff) \
                * np.asarray(plane.normal, float)
            held = Pose(position=p_held.tolist(), rpy=self.start.rpy, rotation=None)
            return self._assemble(Line(end=held, duration=float(self.duration)))
        return cached

    def _assemble(self, motion) -> Case:
        st, fr, w, tk = self.start, self.friction or Friction(), self.wall, self.task
        src = self.robot.source
        robot = Robot(urdf=str(src.path) if src else "", tool_frame=self.robot.tool_frame,
                      package_dirs=[str(p) for p in src.package_dirs] if src else [],
                      locked_joints=list(src.locked_joints) if src else [],
                      q_lock=list(src.q_lock) if src and src.q_lock else None,
                      friction=Friction(_plain(fr.viscous), _plain(fr.coulomb),
                                        float(fr.smoothing_velocity)))
        if isinstance(motion, Line):
            motion = Motion(end=motion.end, duration=motion.duration, profile=motion.profile,
                            start_time=motion.start_time, check_reachable=self.check_reachable)
        wall = _wall_spec(w, tk.tangent)
        start = Start(position=st.position, rotation=st.rotation,
                      rpy=st.rpy if st.rotation is None else None, standoff=self.standoff)
        task = Task(force_axes=tk.force_axes, impedance_axes=tk.impedance_axes, Md=tk.Md,
                    Kd=tk.Kd, Bd=tk.Bd, start=start, seed_posture=_plain(self.seed_posture),
                    motion=motion, force=self.force or Ramp(end=0.0, duration=self.duration),
                    nullspace=tk.nullspace, singularity=tk.singularity)
        sim = Simulation(duration=self.duration, control_period=self.control_period,
                         integration_step=self.integration_step, integrator=self.integrator,
                         torque_limit=self.torque_limit, limits=self.limits,
                         eps_tolerance=self.eps_tolerance)
        return Case(name=self.name, robot=robot, estimate=self.estimate, wall=wall, task=task,
                    simulation=sim, plant=PlantChoice(engine=self.plant, mujoco=self.mujoco),
                    sensors=self.sensors)

    def spec(self, cases: Mapping[str, CompensatorChoice],
             compare: Mapping | None = None) -> Experiment | None:
        """The equivalent ``hic-run`` experiment, or None when a part has no YAML form.

        None for a custom reference, environment, compensator or estimate model,
        an explicit task frame, or a robot not loaded from a file.
        """
        case = self.case(yaml_form=True)
        specs = {n: c for n, c in cases.items() if isinstance(c, NoCompensation | NeuralNetwork)}
        if self.robot.source is None or not case.serialisable or self.task.frame is not None \
                or len(specs) < len(cases):
            return None
        base = case.model_copy(update={"compensator": NoCompensation()})
        return Experiment(
            name=self.name, base=base, compare={k: dict(v) for k, v in (compare or {}).items()},
            cases={n: base.model_copy(update={"name": n, "compensator": c})
                   for n, c in specs.items()},
            overrides={n: {"compensator": c.model_dump(mode="json")} for n, c in specs.items()})

    # ---- building and running

    def scenario(self) -> Scenario:
        """The checked scenario (built once, then cached).

        Raises:
            ConfigError: inconsistent sizes or settings (named).
            ReachabilityError: the start pose cannot be reached from the seed.
            TaskError: the start pose is not on the wall.
        """
        cached = self.__dict__.get("_scenario")
        if cached is None:
            cached = build_scenario(self.case(), self.robot, environment=self.wall,
                                    frame=self.task.frame, tangent=self.task.tangent,
                                    start_on_wall=self.start_on_wall)
            object.__setattr__(self, "_scenario", cached)
        return cached

    def baseline(self) -> SimulationResult:
        """The run without compensation (cached; the off-line network trains on it)."""
        cached = self.__dict__.get("_baseline")
        if cached is None:
            cached = self.scenario().run(NoCompensator(self.scenario().task.m))
            object.__setattr__(self, "_baseline", cached)
        return cached

    def run(self, compensator: CompensatorChoice | None = None, *, name: str = "case",
            baseline: Callable[[], SimulationResult] | None = None) -> CaseRun:
        """Run one case.

        Args:
            compensator: :class:`NoCompensation` (default), :class:`NeuralNetwork`
                or any :class:`Compensator` instance (reset at the start).
            name: case name.
            baseline: returns the uncompensated run to reuse (default:
                :meth:`baseline`).
        """
        spec = NoCompensation() if compensator is None else compensator
        return run_scenario(self.scenario(), spec, name, baseline or self.baseline)

    def run_cases(self, cases: Mapping[str, CompensatorChoice], *,
                  compare: Mapping[str, Mapping[str, float]] | None = None) -> ExperimentRun:
        """Run several compensators on this experiment, in order.

        The uncompensated run is simulated once and shared (it is the
        without-compensation case and the off-line network's training data).

        Args:
            cases: case name → compensator.
            compare: reference numbers printed beside the results.
        """
        if not cases:
            raise ConfigError("cases", "no case to run")
        runs = {name: self.run(spec, name=name) for name, spec in cases.items()}
        return ExperimentRun(self.name, runs, self.spec(cases, compare), dict(compare or {}))
