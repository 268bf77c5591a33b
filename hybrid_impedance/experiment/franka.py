"""Running a config's case on a Franka robot: warm the kernels up, run, close the plant.

``python -m hybrid_impedance.cli.franka configs/fr3_wall.yaml --case with_nn``
(docs/robots.md). The plant is :class:`hybrid_impedance.plants.franka.FrankaPlant`;
``hic-run`` runs the same config through the registry (``plant.engine: franka``), and
this route adds what a robot wants around it: the controller's kernels compiled
before the arm moves, the plant closed whatever happens, its per-cycle record kept.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import ParameterError, SimulationFault
from ..plants.base import Plant
from ..plants.franka import FrankaPlant
from ..plants.franka_options import FrankaOptions

# --------------------------------------------------------------------- running


def load_case(path: str | os.PathLike, case: str = "without_nn",
              overrides: dict | None = None):
    """A case of a franka config (``plant.engine: franka``) and its plant options.

    Args:
        path: the YAML config (e.g. ``configs/fr3_wall.yaml``).
        case: the case's name.
        overrides: ``plant.franka`` options to replace (e.g. ``{"host": ...}``).

    Returns:
        (the case, :class:`FrankaOptions`).

    Raises:
        ParameterError: the config's plant is not ``franka``, or an override is
            not one of its options.
    """
    from ..schema.config import load_config

    path = Path(path)
    c = load_config(path).cases[case]
    options = getattr(c.plant, "franka", None)
    if not isinstance(options, FrankaOptions):
        raise ParameterError("plant.engine", f"{path.name} is not a franka config")
    opts: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                            for k, v in (overrides or {}).items()}
    try:
        options = replace(options, **opts)
    except TypeError as exc:
        raise ParameterError("plant.franka", str(exc)) from None
    return c, options


class _Offline(Plant):
    """Our Pinocchio plant behind a wrapper: the loop takes its Python path, as with the robot."""

    def __init__(self, inner: Plant):
        self.inner, self.n, self.joint_names = inner, inner.n, inner.joint_names
        self.n_env_states = inner.n_env_states

    def reset(self, q0, dq0):
        self.inner.reset(q0, dq0)

    def sense(self):
        return self.inner.sense()

    def advance(self, tau, dt):
        return self.inner.advance(tau, dt)


def warm_up(case, duration: float = 0.05) -> None:
    """Run the case for ``duration`` s on our own plant, through the loop's Python path.

    The controller's numba kernels compile at their first call (measured: 9 s
    on the first control sample of a cold cache, with the arm waiting);
    warming them up before the robot moves keeps that out of the run.
    """
    from ..plants import make_plant
    from ..schema import PlantChoice
    from .run import run_case as _run_case

    def factory(robot, friction, wall, dt):
        return _Offline(make_plant("pinocchio", robot, friction, wall, dt))

    sim = case.simulation.model_copy(update={"duration": duration})
    comp = case.compensator
    if getattr(getattr(comp, "init", None), "method", None) == "offline":
        comp = comp.model_copy(update={"init": comp.init.model_copy(update={"epochs": 1})})
    _run_case(case.model_copy(update={"plant": PlantChoice(engine=factory), "simulation": sim,
                                      "compensator": comp}))


def run_case(case, options: FrankaOptions, *, baseline=None, driver=None):
    """Run one case on the robot; the plant is closed whatever happens.

    Args:
        case: a case from :func:`load_case`.
        options: the plant's options.
        baseline: the uncompensated run's ``SimulationResult`` of the same
            case on the robot, if already run: the uncompensated case then
            returns it instead of running again. The network never trains on
            it: its off-line fit comes from our own plant with the nominal
            model (:func:`hybrid_impedance.experiment.run.run_case`).
        driver: pylibfranka's stand-in for the plant (None: pylibfranka itself; e.g. a
            :class:`~hybrid_impedance.plants.franka.replay.ReplayDriver`).

    Returns:
        (the ``CaseRun``, the :class:`FrankaPlant` of the run: its
        :meth:`~FrankaPlant.record` and :meth:`~FrankaPlant.timing`).

    Raises:
        SimulationFault: the run stopped (the plant, with the samples so far,
            is the fault's ``plant`` attribute).
    """
    from ..schema import PlantChoice
    from .run import run_case as _run_case

    made: list[FrankaPlant] = []

    def factory(robot, friction, wall, dt):
        made.append(FrankaPlant(robot, wall, options, dt, driver=driver))
        return made[-1]

    warm_up(case)
    mine = case.model_copy(update={"plant": PlantChoice(engine=factory)})
    cache = {} if baseline is None else {mine.uncompensated_key(): baseline}
    try:
        run = _run_case(mine, cache=cache)
        if run.result.fault is not None:  # the loop kept the samples; the caller gets the fault
            raise run.result.fault
    except SimulationFault as exc:
        if made:
            made[-1].close()
            exc.plant = made[-1]  # type: ignore[attr-defined]
        raise
    finally:
        for p in made:
            p.close()
    return run, made[-1] if made else None
