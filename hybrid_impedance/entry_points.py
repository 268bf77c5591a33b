"""The package's own entry points: every built-in choice, registered as a plug-in's is.

Each built-in is an :class:`~hybrid_impedance.registry.Entry` named ``*ENTRY`` in the
module of its section type (``hybrid_impedance.schema.compensator:NN_ENTRY``,
``hybrid_impedance.studies.bench.scenarios.paper:ENTRY``, ...), listed in ``pyproject.toml``'s
``[project.entry-points."<group>"]`` under the groups a plug-in uses. The registries
do not read those from the install's metadata (an editable install's metadata is the
one it was installed with, and a source checkout run with ``PYTHONPATH`` has none):
:data:`BUILTINS` below is the same list, which ``tests/test_entry_points.py`` checks
equals ``pyproject.toml``'s entry for entry, in order. Importing the package imports
this module, which registers each entry in its registry, in this order (built-ins
first; the plug-ins' entry points load on a registry's first look-up, and may not
take a built-in's name).
"""

from __future__ import annotations

from importlib import metadata

from . import registry
from .errors import PluginError

__all__ = ["BUILTINS", "REGISTRIES", "register_builtins"]

#: group → ((name, "module:attribute"), ...), bottom of the stack first; the built-ins'
#: order is the registries' (the first is a section's default where it gives no tag).
BUILTINS: dict[str, tuple[tuple[str, str], ...]] = {
    "hybrid_impedance.contact_laws": (
        ("mills_lockhorst", "hybrid_impedance.plants.contact:MILLS_LOCKHORST_ENTRY"),
        ("kelvin_voigt", "hybrid_impedance.plants.contact:KELVIN_VOIGT_ENTRY"),
    ),
    "hybrid_impedance.estimators": (
        ("ideal", "hybrid_impedance.control.estimators:IDEAL_ENTRY"),
        ("finite_difference", "hybrid_impedance.control.estimators:FINITE_DIFFERENCE_ENTRY"),
        ("filtered", "hybrid_impedance.control.estimators:FILTERED_ENTRY"),
        ("kalman", "hybrid_impedance.control.estimators:KALMAN_ENTRY"),
    ),
    "hybrid_impedance.sensors": (
        ("standard", "hybrid_impedance.simulation.sensors:ENTRY"),
    ),
    "hybrid_impedance.environments": (
        ("mills_lockhorst", "hybrid_impedance.schema.plant:MILLS_LOCKHORST_ENTRY"),
        ("kelvin_voigt", "hybrid_impedance.schema.plant:KELVIN_VOIGT_ENTRY"),
        ("cylinder", "hybrid_impedance.schema.surfaces:CYLINDER_ENTRY"),
        ("stepped", "hybrid_impedance.schema.surfaces:STEPPED_ENTRY"),
        ("plane", "hybrid_impedance.schema.surfaces:PLANE_ENTRY"),
    ),
    "hybrid_impedance.plants": (
        ("pinocchio", "hybrid_impedance.schema.plant:PINOCCHIO_ENTRY"),
        ("mujoco", "hybrid_impedance.schema.plant:MUJOCO_ENTRY"),
        ("franka", "hybrid_impedance.schema.plant:FRANKA_ENTRY"),
    ),
    "hybrid_impedance.compensators": (
        ("none", "hybrid_impedance.schema.compensator:NONE_ENTRY"),
        ("nn", "hybrid_impedance.schema.compensator:NN_ENTRY"),
        ("momentum_observer", "hybrid_impedance.schema.compensator:MOMENTUM_OBSERVER_ENTRY"),
        ("disturbance_observer",
         "hybrid_impedance.schema.compensator:DISTURBANCE_OBSERVER_ENTRY"),
        ("time_delay", "hybrid_impedance.schema.compensator:TIME_DELAY_ENTRY"),
        ("adaptive", "hybrid_impedance.schema.compensator:ADAPTIVE_ENTRY"),
        ("rbf", "hybrid_impedance.schema.compensator:RBF_ENTRY"),
        ("identified", "hybrid_impedance.schema.compensator:IDENTIFIED_ENTRY"),
        ("force_integral", "hybrid_impedance.schema.compensator:FORCE_INTEGRAL_ENTRY"),
        ("eso", "hybrid_impedance.schema.compensator:ESO_ENTRY"),
    ),
    "hybrid_impedance.scenarios": (  # issue 26's realism last
        ("paper", "hybrid_impedance.studies.bench.scenarios.paper:ENTRY"),
        ("stiffness", "hybrid_impedance.studies.bench.scenarios.stiffness:ENTRY"),
        ("offset", "hybrid_impedance.studies.bench.scenarios.offset:ENTRY"),
        ("inclined", "hybrid_impedance.studies.bench.scenarios.inclined:ENTRY"),
        ("curved", "hybrid_impedance.studies.bench.scenarios.curved:ENTRY"),
        ("friction", "hybrid_impedance.studies.bench.scenarios.friction:ENTRY"),
        ("payload", "hybrid_impedance.studies.bench.scenarios.payload:ENTRY"),
        ("recontact", "hybrid_impedance.studies.bench.scenarios.recontact:ENTRY"),
        ("sensing", "hybrid_impedance.studies.bench.scenarios.sensing:ENTRY"),
        ("delay", "hybrid_impedance.studies.bench.scenarios.delay:ENTRY"),
        ("actuator", "hybrid_impedance.studies.bench.scenarios.actuator:ENTRY"),
        ("torque_noise", "hybrid_impedance.studies.bench.scenarios.torque_noise:ENTRY"),
        ("rate", "hybrid_impedance.studies.bench.scenarios.rate:ENTRY"),
    ),
}

#: group → its registry.
REGISTRIES: dict[str, registry.Registry] = {
    r.group: r for r in (registry.CONTACT_LAWS, registry.ESTIMATORS, registry.SENSORS,
                         registry.ENVIRONMENTS, registry.PLANTS, registry.COMPENSATORS,
                         registry.SCENARIOS)}


def register_builtins() -> None:
    """Register every built-in of :data:`BUILTINS` in its registry (again: a no-op)."""
    for group, entries in BUILTINS.items():
        for name, value in entries:
            entry = metadata.EntryPoint(name, value, group).load()  # as a plug-in's loads
            if entry.name != name:  # the check a plug-in's entry point gets
                raise PluginError(f"{group} built-in '{name}' ({value}) is an entry "
                                           f"named '{entry.name}'")
            REGISTRIES[group].register(entry)


register_builtins()
