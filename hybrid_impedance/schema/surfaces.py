"""The surfaces that are not one plane, as ``wall`` sections: ``cylinder`` and ``stepped``.

Each is an entry of :data:`~hybrid_impedance.registry.ENVIRONMENTS` (``wall.model``;
``CYLINDER_ENTRY`` and ``STEPPED_ENTRY`` below, the package's entry points, after the
plane walls)
whose section holds its geometry and the contact law of its plane template
(``law``: the paper's ``mills_lockhorst`` with ``Ke1``, ``Ke2``, ``Be``, or
``kelvin_voigt`` with ``K``, ``B``, ``contact_offset``; ``friction`` as a plane
wall's), and builds a :class:`~hybrid_impedance.plants.surfaces.CylinderWall`
or :class:`~hybrid_impedance.plants.surfaces.SteppedWall`. The key rules of a
contact law are written once here, for these and for the plane
:class:`~hybrid_impedance.schema.plant.Wall`.

Both run on our plant (any law) and on MuJoCo (``law: kelvin_voigt``; a
convex cylinder only): MuJoCo's own refusals name the reason.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, get_args

import numpy as np
from pydantic import field_validator, model_validator

from ..errors import ParameterError
from ..plants.contact import ContactLaw, LawWall
from ..plants.environments import Environment, KelvinVoigtWall, MillsLockhorstWall
from ..plants.surfaces import CylinderWall, SteppedWall
from ..registry import (
    CONTACT_LAWS,
    ContactLawContext,
    Entry,
    EnvironmentContext,
    UnknownChoiceError,
)
from .base import Finite, KeyedValueError, NonNegFloat, PosFloat, Spec, Vec3

# the entries (*_ENTRY, build_surface) are the package's entry points, not the schema's names
__all__ = ["ContactLawSpec", "CylinderSurface", "PlaneModel", "PlaneSurface", "SteppedSurface",
           "build_contact_law", "build_law", "check_law"]

#: A ``law`` section: any registered contact law's (chosen by its ``law`` key).
ContactLawSpec = Annotated[Any, CONTACT_LAWS.choice()]


def build_contact_law(spec: Any) -> ContactLaw:
    """The contact law of a validated ``law`` section, by its registered factory.

    Raises:
        ParameterError: the factory's own (on its key), or an object that is no
            :class:`~hybrid_impedance.plants.contact.ContactLaw` (on ``law``).
    """
    law = CONTACT_LAWS.build(spec, ContactLawContext())
    if not isinstance(law, ContactLaw):
        raise ParameterError("law", f"the factory of contact law "
                             f"'{CONTACT_LAWS.entry_of(spec).name}' returned a "
                             f"{type(law).__name__}, not a ContactLaw")
    return law

#: The built-in plane contact laws (``wall.model`` of a plane, ``wall.law`` of a surface).
PlaneModel = Literal["mills_lockhorst", "kelvin_voigt"]

_LAW_KEYS = {"mills_lockhorst": ("Ke1", "Ke2", "Be"), "kelvin_voigt": ("K", "B")}


def check_law(spec: Any, law: str, where: str) -> None:
    """Refuse a missing key of contact law ``law`` or a key of the other one.

    ``where`` is the key that chose the law (``wall.model``, ``law``), for the message.

    Raises:
        KeyedValueError: naming the key.
    """
    need = _LAW_KEYS[law]
    other = tuple(k for name, keys in _LAW_KEYS.items() if name != law for k in keys)
    for key in need:
        if getattr(spec, key) is None:
            raise KeyedValueError(key, f"required key is missing ({where} {law} needs "
                                  f"{', '.join(need)})")
    for key in other:
        if getattr(spec, key) is not None:
            raise KeyedValueError(key, f"is not a parameter of {where} {law}")
    if law == "mills_lockhorst" and spec.contact_offset:
        raise KeyedValueError("contact_offset", f"only for {where} kelvin_voigt")


def build_law(spec: Any, law: str, point: Any, normal: Any,
              where: str) -> MillsLockhorstWall | KelvinVoigtWall:
    """The plane wall of contact law ``law`` with ``spec``'s parameters, at point and normal.

    Raises:
        ParameterError: ``friction`` on the frictionless Mills–Lockhorst law, or
            the plane's own (``normal``).
    """
    if law == "kelvin_voigt":
        return KelvinVoigtWall(np.array(point, dtype=float), np.array(normal, dtype=float),
                               float(spec.K), float(spec.B), spec.contact_offset, spec.friction)
    if spec.friction:
        raise ParameterError("friction", "the mills_lockhorst wall is frictionless; "
                             f"surface friction needs {where}: kelvin_voigt on "
                             "plant.engine: mujoco")
    return MillsLockhorstWall(np.array(point, dtype=float), np.array(normal, dtype=float),
                              float(spec.Ke1), float(spec.Ke2), float(spec.Be))


class _SurfaceLaw(Spec):
    """A surface's contact law: a plane wall's, on the tangent plane under the tool.

    Attributes:
        law: the plane template's contact law: ``mills_lockhorst`` (the paper's,
            eq 8-9) or ``kelvin_voigt`` (f = K d + B ḋ; the only one MuJoCo models).
        Ke1: mills_lockhorst spring in series with the damper, N/m.
        Ke2: mills_lockhorst parallel spring, N/m.
        Be: mills_lockhorst damping, N·s/m.
        K: kelvin_voigt stiffness, N/m.
        B: kelvin_voigt damping, N·s/m.
        contact_offset: kelvin_voigt, m: contact starts this far in front of the surface.
        friction: Coulomb μ along the surface (plant.engine: mujoco, law: kelvin_voigt).
    """

    law: PlaneModel | Any = "mills_lockhorst"
    Ke1: PosFloat | None = None
    Ke2: PosFloat | None = None
    Be: PosFloat | None = None
    K: PosFloat | None = None
    B: NonNegFloat | None = None
    contact_offset: NonNegFloat = 0.0
    friction: NonNegFloat = 0.0

    @field_validator("law", mode="before")
    @classmethod
    def _law_section(cls, v: Any) -> Any:
        # a built-in's name: the flat keys below (as before); a mapping: a registered law's
        # section (a plug-in law has no flat keys here)
        if not isinstance(v, str):
            return CONTACT_LAWS.validate(v)
        if v not in get_args(PlaneModel):
            try:
                CONTACT_LAWS.entry(v)
            except UnknownChoiceError as exc:  # one line listing the registered laws
                raise ValueError(str(exc)) from None
            raise ValueError(f"contact law '{v}' takes its keys in a section: "
                             f"law: {{law: {v}, ...}}")
        return v

    @model_validator(mode="after")
    def _law_keys(self) -> _SurfaceLaw:
        if isinstance(self.law, str):
            check_law(self, self.law, "law")
            return self
        for key in ("Ke1", "Ke2", "Be", "K", "B"):
            if getattr(self, key) is not None:
                raise KeyedValueError(key, "is a key of the law section here (law: {law: "
                                      f"{CONTACT_LAWS.entry_of(self.law).name}, ...}})")
        for key in ("contact_offset", "friction"):
            if getattr(self, key):
                raise KeyedValueError(key, "is a key of the law section here")
        return self

    def contact(self, point: Any = (0.0, 0.0, 0.0),
                normal: Any = (0.0, 0.0, 1.0)
                ) -> MillsLockhorstWall | KelvinVoigtWall | ContactLaw:
        """The plane template (its point and normal are not used by a surface), or the law.

        Raises:
            ParameterError: on ``law.<key>`` for a law section's own.
        """
        if isinstance(self.law, str):
            return build_law(self, self.law, point, normal, "law")
        try:
            law = build_contact_law(self.law)
            wall = law.plane_wall(np.asarray(point, dtype=float), np.asarray(normal, dtype=float))
        except ParameterError as exc:
            raise ParameterError(f"law.{exc.key}", exc.message) from None
        return law if wall is None else wall  # type: ignore[return-value]


class CylinderSurface(_SurfaceLaw):
    """A cylinder pressed from outside (convex) or inside (``concave``).

    :class:`~hybrid_impedance.plants.surfaces.CylinderWall`: the normal turns as
    the tool slides around the axis. It is not a plane: the case needs
    ``task.frame``. MuJoCo models the convex one only (its cylinders are solid).

    Attributes:
        point: (3,) a point of the axis, world, m.
        axis: (3,) the axis direction, world (normalized).
        radius: m, the cylinder's radius R.
        concave: press on the inside instead of the outside.
    """

    _key: ClassVar[str] = "wall"
    model: Literal["cylinder"] = "cylinder"
    point: Vec3
    axis: Vec3
    radius: PosFloat
    concave: bool = False

    def build(self) -> CylinderWall:
        """The environment this section describes.

        Raises:
            ParameterError: on this section's key (``axis``, ``friction``).
        """
        return CylinderWall(np.array(self.point, dtype=float), np.array(self.axis, dtype=float),
                            float(self.radius), self.contact(), self.concave)


class SteppedSurface(_SurfaceLaw):
    """A plane with a step: beyond a line on it the surface lies ``depth`` further back.

    :class:`~hybrid_impedance.plants.surfaces.SteppedWall`. Without ``task.frame``
    the task frame is the plane's (at ``point``, x along ``tangent``), as a
    plane wall's.

    Attributes:
        point: (3,) a point of the upper plane, world, m.
        normal: (3,) its outward normal (towards free space).
        tangent: (3,) the slide's direction along the surface (made orthogonal to
            the normal); the task x axis when the case gives no ``task.frame``.
        at: m, where the step is, along ``tangent`` from ``point``.
        depth: m, the step's height (> 0: the surface drops away from the tool).
    """

    _key: ClassVar[str] = "wall"
    model: Literal["stepped"] = "stepped"
    point: Vec3
    normal: Vec3
    tangent: Vec3
    at: Finite
    depth: Finite

    def build(self) -> SteppedWall:
        """The environment this section describes.

        Raises:
            ParameterError: on this section's key (``normal``, ``tangent``, ``friction``).
        """
        return SteppedWall(np.array(self.point, dtype=float), np.array(self.normal, dtype=float),
                           np.array(self.tangent, dtype=float), float(self.at),
                           float(self.depth), self.contact())



class PlaneSurface(Spec):
    """A plane wall of any registered contact law: ``wall: {model: plane, law: {law: ...}}``.

    With a built-in law it is that law's compiled plane wall (``law: {law:
    mills_lockhorst, ...}`` runs as ``model: mills_lockhorst`` with the same
    keys does); with a plug-in's, a :class:`~hybrid_impedance.plants.contact.LawWall`.

    Attributes:
        point: (3,) a point of the plane in world, m.
        normal: (3,) its outward normal (towards free space).
        tangent: (3,) world direction of the task x axis, projected on the plane
            (None: the world axis most orthogonal to the normal).
        law: the contact law's section (``law: <name>`` and its keys).
    """

    _key: ClassVar[str] = "wall"
    model: Literal["plane"] = "plane"
    point: Vec3
    normal: Vec3
    tangent: Vec3 | None = None
    law: ContactLawSpec

    def build(self) -> Environment:
        """The environment this section describes.

        Raises:
            ParameterError: on this section's key (``normal``, ``law.<key>``).
        """
        point, normal = np.array(self.point, dtype=float), np.array(self.normal, dtype=float)
        try:
            law = build_contact_law(self.law)
            wall = law.plane_wall(point, normal)
        except ParameterError as exc:
            raise ParameterError(f"law.{exc.key}", exc.message) from None
        return LawWall(point, normal, law) if wall is None else wall


def build_surface(spec: CylinderSurface | SteppedSurface | PlaneSurface,
                  ctx: EnvironmentContext) -> Environment:
    """The registry's factory of a surface: ``spec.build()``."""
    return spec.build()


# the package's entry points (group hybrid_impedance.environments), registered from
# hybrid_impedance.entry_points as a plug-in's ENTRY is
CYLINDER_ENTRY = Entry("cylinder", CylinderSurface, build_surface)
STEPPED_ENTRY = Entry("stepped", SteppedSurface, build_surface)
PLANE_ENTRY = Entry("plane", PlaneSurface, build_surface)
