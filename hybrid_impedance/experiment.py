"""From a validated config to objects, and running an experiment's cases.

This is the glue between the config layer and the library: it turns a
:class:`~hybrid_impedance.config.CaseConfig` into a model, a wall, a task, a
controller and references, then runs the simulation loop.
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np

from .api import (
    CaseRun,
    CompensatorSpec,
    ContactExperiment,
    HybridTask,
    Line,
    NeuralNetwork,
    NoCompensation,
    Nullspace,
    Perturbation,
    Pose,
    Ramp,
    Scenario,
    load_weights,
    network_inputs,
)
from .compensators import LearningRule
from .config import CaseConfig, CompensatorConfig, ExperimentConfig
from .controller import SingularityDamping
from .environment import MillsLockhorstWall
from .errors import ConfigError, HybridImpedanceError
from .estimators import AccelerationSpec
from .limits import Limits
from .model import Friction, RobotModel, load_urdf
from .sensors import EncoderSpec, ForceSensorSpec, SensorSpec
from .simulation import SimulationResult

__all__ = ["CaseRun", "Scenario", "build_scenario", "case_seed", "check_experiment",
           "compensator_spec", "experiment_from_config", "network_inputs", "run_case",
           "run_experiment"]


def experiment_from_config(cfg: CaseConfig, robot: RobotModel | None = None) -> ContactExperiment:
    """The :class:`~hybrid_impedance.api.ContactExperiment` a case config describes.

    Args:
        cfg: a validated case.
        robot: the arm, when already loaded from ``cfg.robot`` (shared between cases).
    """
    rc = cfg.robot
    if robot is None:
        robot = load_urdf(rc.urdf, rc.tool_frame, package_dirs=rc.package_dirs,
                          locked_joints=rc.locked_joints, q_lock=rc.q_lock)
    wc, tc, sc, ec = cfg.wall, cfg.task, cfg.simulation, cfg.estimate
    ns = tc.nullspace
    task = HybridTask(
        force_axes=tuple(tc.force_axes), impedance_axes=tuple(tc.impedance_axes),
        Md=tc.Md, Kd=tc.Kd, Bd=tc.Bd, tangent=wc.tangent,
        nullspace=None if ns is None else Nullspace(ns.stiffness, ns.damping, ns.posture),
        singularity=SingularityDamping(tc.singularity.sigma_threshold,
                                       tc.singularity.max_damping))
    mc, fc, lc = tc.motion, tc.force, sc.limits
    return ContactExperiment(
        robot=robot,
        wall=MillsLockhorstWall(np.array(wc.point), np.array(wc.normal), wc.Ke1, wc.Ke2, wc.Be),
        task=task,
        start=Pose(tc.start.position, tc.start.rpy),
        seed_posture=tc.seed_posture,
        duration=sc.duration,
        motion=Line(Pose(mc.end.position, mc.end.rpy), mc.duration, mc.profile, mc.start_time),
        force=Ramp(fc.end, fc.duration, fc.start, fc.profile, fc.start_time),
        estimate=Perturbation(ec.mass_scale, ec.com_scale, ec.inertia_scale),
        friction=Friction(rc.friction.viscous, rc.friction.coulomb,
                          rc.friction.smoothing_velocity),
        control_period=sc.control_period,
        integration_step=sc.integration_step,
        integrator=sc.integrator,
        torque_limit=sc.torque_limit,
        limits=Limits(lc.torque, lc.velocity_factor, lc.position_margin,
                      lc.torque_divergence_factor),
        eps_tolerance=sc.eps_tolerance,
        standoff=tc.start.standoff,
        check_reachable=mc.check_reachable,
        name=cfg.name,
        **sensor_specs(cfg),
    )


def sensor_specs(cfg: CaseConfig) -> dict:
    """``sensors`` and ``acceleration`` of :class:`ContactExperiment` from a case's
    ``sensors`` section (the noise seeded by the case's ``seed``)."""
    sc = cfg.sensors
    e, f = sc.encoder, sc.force
    return {"sensors": SensorSpec(
                EncoderSpec(e.counts_per_rev, e.velocity, e.velocity_noise),
                ForceSensorSpec(f.noise, f.torque_noise, tuple(f.bias), f.filter, f.cutoff,
                                f.order),
                sc.delay, cfg.seed),
            "acceleration": AccelerationSpec(**sc.acceleration.model_dump())}


def build_scenario(cfg: CaseConfig, robot: RobotModel | None = None) -> Scenario:
    """Build a checked :class:`Scenario` from a case config.

    Raises:
        ConfigError, URDFError, TaskError: with the offending key or name.
    """
    return experiment_from_config(cfg, robot).scenario()


def case_seed(cfg: CaseConfig) -> int:
    """The seed of a case's random numbers: ``compensator.init.seed``, else ``seed``."""
    s = cfg.compensator.init.seed
    return cfg.seed if s is None else s


def compensator_spec(cc: CompensatorConfig, seed: int = 0) -> CompensatorSpec:
    """The compensator a config section describes (``seed`` when it gives none)."""
    if cc.type == "none":
        return NoCompensation()
    return NeuralNetwork(hidden=cc.hidden, eta=cc.eta, alpha=cc.alpha, init=cc.init.method,
                         epochs=cc.init.epochs, seed=seed if cc.init.seed is None
                         else cc.init.seed, scale=cc.init.scale, file=cc.init.file,
                         learning=LearningRule(**cc.learning.model_dump()))


def _uncompensated_key(cfg: CaseConfig) -> str:
    d = cfg.model_dump(mode="json")
    d.pop("name")
    d["compensator"] = {"type": "none"}
    return json.dumps(d, sort_keys=True)


def run_case(cfg: CaseConfig, *, cache: dict | None = None,
             robot: RobotModel | None = None) -> CaseRun:
    """Build and run one case. ``cache`` shares uncompensated runs between cases
    (the without-NN case doubles as the with-NN case's off-line training data)."""
    cache = {} if cache is None else cache
    exp = experiment_from_config(cfg, robot)
    key = _uncompensated_key(cfg)

    def baseline() -> SimulationResult:
        if key not in cache:
            cache[key] = exp.baseline()
        return cache[key]

    run = exp.run(compensator_spec(cfg.compensator, cfg.seed), name=cfg.name,
                  baseline=baseline)
    run.config = cfg
    return run


def _case_names(cfg: ExperimentConfig, cases: list[str] | None) -> list[str]:
    names = list(cfg.cases) if cases is None else cases
    for c in names:
        if c not in cfg.cases:
            raise ConfigError("cases", f"no case '{c}'; cases: {', '.join(cfg.cases)}")
    return names


def _robot(robots: dict, cfg: CaseConfig) -> RobotModel:
    rc = cfg.robot
    key = json.dumps(rc.model_dump(mode="json", exclude={"friction"}), sort_keys=True)
    if key not in robots:
        robots[key] = load_urdf(rc.urdf, rc.tool_frame, package_dirs=rc.package_dirs,
                                locked_joints=rc.locked_joints, q_lock=rc.q_lock)
    return robots[key]


def _check_case(case: CaseConfig, robots: dict) -> None:
    scenario = build_scenario(case, _robot(robots, case))
    spec = compensator_spec(case.compensator, case.seed)
    if isinstance(spec, NeuralNetwork) and spec.init == "file":
        load_weights(spec, scenario.task.m)


def check_experiment(cfg: ExperimentConfig, cases: list[str] | None = None) -> None:
    """Build every named case's scenario without running it: all bad input
    (URDF, names, reachability, limits, weights files) is reported before the
    first case runs, not hours into a sweep.

    Raises:
        ConfigError, URDFError, TaskError: the first problem found; prefixed
            with ``case <name>:`` when only that case (not the base) has it.
    """
    robots: dict = {}
    for name in _case_names(cfg, cases):
        try:
            _check_case(cfg.cases[name], robots)
        except HybridImpedanceError as exc:
            if len(cfg.cases) > 1 and _error_of(cfg.base, robots) != str(exc):
                exc.args = (f"case {name}: {exc}",)  # the message stays one line
            raise


def _error_of(case: CaseConfig, robots: dict) -> str | None:
    try:
        _check_case(case, robots)
    except HybridImpedanceError as exc:
        return str(exc)
    return None


def run_experiment(cfg: ExperimentConfig, cases: list[str] | None = None,
                   progress: Callable[[str], None] | None = None) -> dict[str, CaseRun]:
    """Run the named cases (default: all) of an experiment, in order."""
    names = _case_names(cfg, cases)
    cache: dict = {}
    robots: dict = {}
    out = {}
    for name in names:
        if progress:
            progress(name)
        out[name] = run_case(cfg.cases[name], cache=cache, robot=_robot(robots, cfg.cases[name]))
    return out
