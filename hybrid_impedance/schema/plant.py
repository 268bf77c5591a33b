"""The plant's sections: the arm (``robot``), its estimate (``estimate``), the wall, the engine.

The built-in plane walls' and engines' entries are here, beside their sections
(``MILLS_LOCKHORST_ENTRY``, ..., ``FRANKA_ENTRY``: the package's entry points of
:data:`~hybrid_impedance.registry.ENVIRONMENTS` and
:data:`~hybrid_impedance.registry.PLANTS`, registered from ``hybrid_impedance.entry_points``;
the ``cylinder`` and ``stepped`` surfaces' in :mod:`.surfaces`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field, PrivateAttr, model_serializer, model_validator

from ..plants import PlantEngine, make_plant
from ..plants.actuation import ActuationSpec
from ..plants.base import Plant
from ..plants.environments import KelvinVoigtWall, MillsLockhorstWall
from ..plants.franka_options import FrankaOptions
from ..plants.options import MujocoOptions
from ..registry import Entry, EnvironmentContext, PlantContext
from ..robot.model import Friction, RobotModel
from .base import Finite, KeyedValueError, NonNegFloat, PosFloat, Spec, Vec3, omit_defaults
from .surfaces import PlaneModel, build_law, check_law

# the entries (*_ENTRY, build_wall) are the package's entry points, not the schema's names
__all__ = ["FrankaPlantChoice", "Payload", "Perturbation", "PlantChoice", "Robot", "Scale", "Wall"]


Scale = PosFloat | Annotated[list[PosFloat], Field(min_length=1)]


class Perturbation(Spec):
    """The controller's model: the plant's inertial parameters scaled per body.

    Each factor is a scalar or one per joint body; mass, centre-of-mass vector
    and rotational inertia are scaled (the paper's "20 % in all the terms" is
    ``Perturbation(1.2, 1.2, 1.2)``). ``Perturbation()`` is a perfect model.
    """

    _key: ClassVar[str] = "estimate"
    mass_scale: Scale = 1.0
    com_scale: Scale = 1.0
    inertia_scale: Scale = 1.0

    @classmethod
    def uniform(cls, scale: float) -> Perturbation:
        """Every inertial term times ``scale``."""
        return cls(mass_scale=scale, com_scale=scale, inertia_scale=scale)


class Robot(Spec):
    """The arm, as a URDF file, and its joint friction (the plant's only).

    :meth:`of` makes the section of an arm already loaded, which the builder
    then uses as it is.
    """

    _key: ClassVar[str] = "robot"
    urdf: str
    tool_frame: str
    package_dirs: list[str] = []
    locked_joints: list[str] = []
    q_lock: list[Finite] | None = None
    friction: Friction = Friction()
    _model: RobotModel | None = PrivateAttr(None)

    @classmethod
    def of(cls, model: RobotModel, friction: Friction | None = None) -> Robot:
        """The section of a loaded arm (its file, tool frame and locks), with ``friction``.

        An arm not loaded from a file has ``urdf: ""`` (the case has no YAML form).
        """
        src, fr = model.source, friction or Friction()
        robot = cls(urdf=str(src.path) if src else "", tool_frame=model.tool_frame,
                    package_dirs=[str(p) for p in src.package_dirs] if src else [],
                    locked_joints=list(src.locked_joints) if src else [],
                    q_lock=list(src.q_lock) if src and src.q_lock else None,
                    friction=Friction(_plain(fr.viscous), _plain(fr.coulomb),
                                      float(fr.smoothing_velocity)))
        robot._model = model
        return robot

    @property
    def model(self) -> RobotModel | None:
        """The loaded arm this section was made of (:meth:`of`), or None."""
        return self._model

    def load(self) -> RobotModel:
        """The arm (not cached; :func:`hybrid_impedance.experiment.build.load_robot` caches)."""
        from ..errors import FrameNotFoundError, JointNotFoundError
        from ..robot.urdf import load_urdf

        if self._model is not None:
            return self._model
        try:
            return load_urdf(self.urdf, self.tool_frame, package_dirs=self.package_dirs,
                             locked_joints=self.locked_joints, q_lock=self.q_lock)
        except (FrameNotFoundError, JointNotFoundError) as exc:  # name the config key
            key = "robot.tool_frame" if isinstance(exc, FrameNotFoundError) \
                else "robot.locked_joints"
            exc.args = (f"{key}: {exc}",)
            raise


def _plain(v: Any) -> Any:
    """A YAML-friendly float or list of floats."""
    a = np.asarray(v, dtype=float)
    return float(a) if a.ndim == 0 else a.tolist()


class Wall(Spec):
    """A plane wall, and the task frame's x direction on it.

    ``model`` picks the contact law: ``mills_lockhorst`` (the paper's, eq 8-9;
    ``Ke1``, ``Ke2``, ``Be``) or ``kelvin_voigt`` (f = K d + B ḋ, MuJoCo's
    native contact; ``K``, ``B``, ``contact_offset``). ``friction`` is the
    Coulomb coefficient along the surface, modelled by the MuJoCo plant only.
    Both are entries of :data:`hybrid_impedance.registry.ENVIRONMENTS`; an
    environment of another package has a section type of its own.

    Attributes:
        point: (3,) a point of the plane in world, m.
        normal: (3,) its outward normal (towards free space).
        tangent: (3,) world direction of the task x axis, projected on the
            plane (None: the world axis most orthogonal to the normal).
    """

    _key: ClassVar[str] = "wall"
    model: PlaneModel = "mills_lockhorst"
    point: Vec3
    normal: Vec3
    tangent: Vec3 | None = None
    Ke1: PosFloat | None = None
    Ke2: PosFloat | None = None
    Be: PosFloat | None = None
    K: PosFloat | None = None                 # kelvin_voigt stiffness, N/m
    B: NonNegFloat | None = None              # kelvin_voigt damping, N·s/m
    contact_offset: NonNegFloat = 0.0         # kelvin_voigt, m
    friction: NonNegFloat = 0.0               # Coulomb μ (plant.engine: mujoco)

    @model_validator(mode="after")
    def _model_keys(self) -> Wall:
        check_law(self, self.model, "wall.model")
        return self

    def build(self) -> MillsLockhorstWall | KelvinVoigtWall:
        """The environment this section describes.

        Raises:
            ParameterError: on this section's key (``normal``, ``friction``).
        """
        return build_law(self, self.model, self.point, self.normal, "wall.model")


class Payload(Spec):
    """An unmodelled rigid payload fixed to the tool mid-run; the controller is not told.

    The simulated plants (``pinocchio``, ``mujoco``) carry it from the first
    control sample at or after ``at`` to the end of the run (docs/engines.md);
    a plant that cannot take one (``franka``) is refused before the run.

    Attributes:
        mass: kg, > 0.
        at: when it is attached, s; ≥ 0, at most the run's last control sample.
        com: its centre of mass in the tool frame, m.
        inertia: its principal moments about its centre of mass along the tool
            frame's axes, kg·m²; [0, 0, 0]: a point mass.
    """

    _key: ClassVar[str] = "payload"
    mass: PosFloat
    at: NonNegFloat
    com: Vec3 = [0.0, 0.0, 0.0]
    inertia: Annotated[list[NonNegFloat], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]

    @model_validator(mode="after")
    def _triangle(self) -> Payload:
        a, b, c = sorted(self.inertia)
        if c > a + b + 1e-12 * max(c, 1.0):
            raise KeyedValueError("inertia", f"principal moments {list(self.inertia)} are "
                                  "not a rigid body's: the largest exceeds the sum of the "
                                  "other two")
        return self


class PlantChoice(Spec):
    """The physics engine of the true arm: ours (``pinocchio``) or ``mujoco``.

    ``engine`` may also be a callable ``(robot, friction, environment,
    control_period) -> Plant`` from Python (no YAML form). Both names are
    entries of :data:`~hybrid_impedance.registry.PLANTS`; another package's
    engine has a section type of its own.

    Attributes:
        actuation: the actuators between the controller's command and the
            joints, on both engines: delay, bandwidth, noise, ripple
            (:class:`~hybrid_impedance.plants.actuation.ActuationSpec`; default
            ideal, and then left out of a saved config).
    """

    _key: ClassVar[str] = "plant"
    engine: PlantEngine | Callable[..., Plant] = "pinocchio"
    mujoco: MujocoOptions = MujocoOptions()
    actuation: ActuationSpec = ActuationSpec()

    @model_serializer(mode="wrap")
    def _omit_ideal_actuation(self, handler: Any) -> Any:
        # ideal actuators: saved configs (and their SHA-256) as before
        return omit_defaults(handler(self), self, "actuation")


def _builtin_plant(spec: PlantChoice, ctx: PlantContext) -> Plant:
    """Our plant or MuJoCo's (or the callable's), from the section and the case."""
    return make_plant(spec.engine, ctx.robot, ctx.friction, ctx.environment,
                      ctx.control_period, substeps=ctx.substeps, integrator=ctx.integrator,
                      mujoco=spec.mujoco, actuation=spec.actuation)


class FrankaPlantChoice(Spec):
    """A Franka FR3 through libfranka (``pip install 'hybrid-impedance[franka]'``).

    The true arm is the robot (or franky-sim, which speaks its protocol): the
    case's friction and wall describe nothing it simulates; the wall's normal
    gives the normal force the run logs. docs/robots.md says how to run it.

    Attributes:
        franka: the robot's address, real-time mode, wrench source, limits and
            collision thresholds (:class:`~hybrid_impedance.plants.franka_options.FrankaOptions`).
    """

    _key: ClassVar[str] = "plant"
    engine: Literal["franka"] = "franka"
    franka: FrankaOptions = FrankaOptions()


def _franka_plant(spec: FrankaPlantChoice, ctx: PlantContext) -> Plant:
    """The Franka plant (it connects when the run resets it, not here)."""
    from ..plants.franka import FrankaPlant

    return FrankaPlant(ctx.robot, ctx.environment, spec.franka, ctx.control_period)


def build_wall(spec: Wall, ctx: EnvironmentContext) -> MillsLockhorstWall | KelvinVoigtWall:
    """The registry's factory of a plane wall: ``spec.build()``."""
    return spec.build()


# the package's entry points (hybrid_impedance.environments, hybrid_impedance.plants),
# registered from hybrid_impedance.entry_points as a plug-in's ENTRY is
MILLS_LOCKHORST_ENTRY = Entry("mills_lockhorst", Wall, build_wall)
KELVIN_VOIGT_ENTRY = Entry("kelvin_voigt", Wall, build_wall)
PINOCCHIO_ENTRY = Entry("pinocchio", PlantChoice, _builtin_plant)
MUJOCO_ENTRY = Entry("mujoco", PlantChoice, _builtin_plant)
FRANKA_ENTRY = Entry("franka", FrankaPlantChoice, _franka_plant)
