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
    network_inputs,
)
from .config import CaseConfig, CompensatorConfig, ExperimentConfig
from .controller import SingularityDamping
from .environment import MillsLockhorstWall
from .errors import ConfigError
from .model import Friction, RobotModel, load_urdf
from .simulation import SimulationResult

__all__ = ["CaseRun", "Scenario", "build_scenario", "compensator_spec", "experiment_from_config",
           "network_inputs", "run_case", "run_experiment"]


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
    mc, fc = tc.motion, tc.force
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
        eps_tolerance=sc.eps_tolerance,
        name=cfg.name,
    )


def build_scenario(cfg: CaseConfig, robot: RobotModel | None = None) -> Scenario:
    """Build a checked :class:`Scenario` from a case config.

    Raises:
        ConfigError, URDFError, TaskError: with the offending key or name.
    """
    return experiment_from_config(cfg, robot).scenario()


def compensator_spec(cc: CompensatorConfig) -> CompensatorSpec:
    """The compensator a config section describes."""
    if cc.type == "none":
        return NoCompensation()
    return NeuralNetwork(hidden=cc.hidden, eta=cc.eta, alpha=cc.alpha, init=cc.init.method,
                         epochs=cc.init.epochs, seed=cc.init.seed, scale=cc.init.scale,
                         file=cc.init.file)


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

    run = exp.run(compensator_spec(cfg.compensator), name=cfg.name, baseline=baseline)
    run.config = cfg
    return run


def run_experiment(cfg: ExperimentConfig, cases: list[str] | None = None,
                   progress: Callable[[str], None] | None = None) -> dict[str, CaseRun]:
    """Run the named cases (default: all) of an experiment, in order."""
    names = list(cfg.cases) if cases is None else cases
    for c in names:
        if c not in cfg.cases:
            raise ConfigError("cases", f"no case '{c}'; cases: {', '.join(cfg.cases)}")
    cache: dict = {}
    robots: dict = {}
    out = {}
    for name in names:
        if progress:
            progress(name)
        rc = cfg.cases[name].robot
        key = json.dumps(rc.model_dump(mode="json", exclude={"friction"}), sort_keys=True)
        if key not in robots:
            robots[key] = load_urdf(rc.urdf, rc.tool_frame, package_dirs=rc.package_dirs,
                                    locked_joints=rc.locked_joints, q_lock=rc.q_lock)
        out[name] = run_case(cfg.cases[name], cache=cache, robot=robots[key])
    return out
