"""A starter experiment for an arm the project has no config for (``hic-init``).

:func:`tool_candidates` lists the links that could be an arm's tool frame;
:func:`inspect_arm` reads what a new user needs to know about an arm: its
joints and limits, masses, the tool frame's pose and axes at a seed posture,
which tool axis points out of the gripper, and how far the arm reaches.
:func:`starter_config` turns that into a ``hic-run`` config (a plain mapping):
a start pose on a wall or a table, within reach, the tool axis into the
surface, a slide along it and a force ramp, with gains, friction and the
singularity threshold scaled to the arm. The rules are in docs/arms.md
("Your own arm"); every choice is also returned as a line of text.

:mod:`.inspection` reads the arm, :mod:`.config` writes the config; every
name is importable from here.
"""

from .config import (
    FRICTION_EFFORT_FRACTION,
    OMEGA_N,
    PAPER_FRICTION,
    SMOOTHING,
    StarterConfig,
    Surface,
    friction_of,
    starter_config,
)
from .inspection import (
    ERD_PREFIX,
    ArmFrames,
    ArmInspection,
    ToolCandidate,
    inspect_arm,
    resolve_urdf,
    tool_candidates,
)

__all__ = ["ERD_PREFIX", "FRICTION_EFFORT_FRACTION", "OMEGA_N", "PAPER_FRICTION", "SMOOTHING",
           "ArmFrames", "ArmInspection", "StarterConfig", "Surface", "ToolCandidate",
           "friction_of", "inspect_arm", "resolve_urdf", "starter_config", "tool_candidates"]
