"""The plant's sections: the arm (``robot``), its estimate (``estimate``), the wall, the engine."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from ..errors import ConfigError, ParameterError
from ..plants.base import Plant
from ..plants.environments import KelvinVoigtWall, MillsLockhorstWall
from ..plants.options import MujocoOptions
from ..robot.model import Friction, RobotModel
from .base import Finite, KeyedValueError, NonNegFloat, PosFloat, Spec, Vec3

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
    """The arm, as a URDF file, and its joint friction (the plant's only)."""

    _key: ClassVar[str] = "robot"
    urdf: str
    tool_frame: str
    package_dirs: list[str] = []
    locked_joints: list[str] = []
    q_lock: list[Finite] | None = None
    friction: Friction = Friction()

    def load(self) -> RobotModel:
        """The arm (not cached; :func:`hybrid_impedance.experiment.run.load_robot` caches)."""
        from ..errors import FrameNotFoundError, JointNotFoundError
        from ..robot.urdf import load_urdf

        try:
            return load_urdf(self.urdf, self.tool_frame, package_dirs=self.package_dirs,
                             locked_joints=self.locked_joints, q_lock=self.q_lock)
        except (FrameNotFoundError, JointNotFoundError) as exc:  # name the config key
            key = "robot.tool_frame" if isinstance(exc, FrameNotFoundError) \
                else "robot.locked_joints"
            exc.args = (f"{key}: {exc}",)
            raise


class Wall(Spec):
    """A plane wall, and the task frame's x direction on it.

    ``model`` picks the contact law: ``mills_lockhorst`` (the paper's, eq 8-9;
    ``Ke1``, ``Ke2``, ``Be``) or ``kelvin_voigt`` (f = K d + B ḋ, MuJoCo's
    native contact; ``K``, ``B``, ``contact_offset``). ``friction`` is the
    Coulomb coefficient along the surface, modelled by the MuJoCo plant only.
    """

    _key: ClassVar[str] = "wall"
    type: Literal["mills_lockhorst"] = "mills_lockhorst"
    model: Literal["mills_lockhorst", "kelvin_voigt"] = "mills_lockhorst"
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
        need = ("Ke1", "Ke2", "Be") if self.model == "mills_lockhorst" else ("K", "B")
        other = ("K", "B") if self.model == "mills_lockhorst" else ("Ke1", "Ke2", "Be")
        for key in need:
            if getattr(self, key) is None:
                raise KeyedValueError(key, f"required key is missing (wall.model {self.model} "
                                      f"needs {', '.join(need)})")
        for key in other:
            if getattr(self, key) is not None:
                raise KeyedValueError(key, f"is not a parameter of wall.model {self.model}")
        if self.model == "mills_lockhorst" and self.contact_offset:
            raise KeyedValueError("contact_offset", "only for wall.model kelvin_voigt")
        return self

    def build(self) -> MillsLockhorstWall | KelvinVoigtWall:
        """The environment this section describes."""
        try:
            if self.model == "kelvin_voigt":
                return KelvinVoigtWall(np.array(self.point), np.array(self.normal),
                                       float(self.K), float(self.B),  # type: ignore[arg-type]
                                       self.contact_offset, self.friction)
            if self.friction:
                raise ParameterError("friction", "the mills_lockhorst wall is frictionless; "
                                     "surface friction needs wall.model: kelvin_voigt on "
                                     "plant.engine: mujoco")
            return MillsLockhorstWall(np.array(self.point), np.array(self.normal),
                                      float(self.Ke1), float(self.Ke2),  # type: ignore[arg-type]
                                      float(self.Be))  # type: ignore[arg-type]
        except ParameterError as exc:
            raise ConfigError(f"wall.{exc.key}", exc.message) from None


class PlantChoice(Spec):
    """The physics engine of the true arm: ours (``pinocchio``) or ``mujoco``.

    ``engine`` may also be a callable ``(robot, friction, environment,
    control_period) -> Plant`` from Python (no YAML form).
    """

    _key: ClassVar[str] = "plant"
    engine: Literal["pinocchio", "mujoco"] | Callable[..., Plant] = "pinocchio"
    mujoco: MujocoOptions = MujocoOptions()
