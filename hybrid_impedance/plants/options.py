"""Engine options as plain values (importing this module does not load MuJoCo)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from ..errors import ParameterError

MujocoIntegrator = Literal["implicitfast", "implicit", "rk4", "euler"]
#: MuJoCo integrators by their config name.
MUJOCO_INTEGRATORS: tuple[str, ...] = get_args(MujocoIntegrator)


@dataclass(frozen=True)
class MujocoOptions:
    """Settings of the MuJoCo plant.

    Attributes:
        timestep: MuJoCo's step, s; the control period must be a whole
            number of steps (the torque is held over them).
        integrator: ``implicitfast`` (MuJoCo's recommended default),
            ``implicit``, ``rk4`` or ``euler``.
        tool_radius: radius of the tool sphere that touches the wall, m; the
            MuJoCo plane is placed so that contact starts where our own
            wall's does (see docs/engines.md).
        impedance: MuJoCo's solimp impedance (d0 = dwidth); near its
            minimum 1e-4 the contact force is K d + B ḋ (docs/engines.md).
    """

    timestep: float = 2.5e-4
    integrator: MujocoIntegrator = "rk4"
    tool_radius: float = 0.005
    impedance: float = 1e-4

    def __post_init__(self):
        if not self.timestep > 0:
            raise ParameterError("timestep", f"must be > 0 s, got {self.timestep}")
        if self.integrator not in MUJOCO_INTEGRATORS:
            raise ParameterError("integrator", f"unknown integrator "
                                 f"'{self.integrator}'; valid: {', '.join(MUJOCO_INTEGRATORS)}")
        if not self.tool_radius > 0:
            raise ParameterError("tool_radius", f"must be > 0 m, got "
                                 f"{self.tool_radius}")
        if not 1e-4 <= self.impedance < 1:
            raise ParameterError("impedance", f"must be in [1e-4, 1), got "
                                 f"{self.impedance}")

    def steps_per_period(self, control_period: float) -> int:
        """MuJoCo steps per control period.

        Raises:
            ParameterError: on ``timestep`` when the period is not a
                whole number of steps.
        """
        ratio = control_period / self.timestep
        k = round(ratio)
        if k < 1 or abs(ratio - k) > 1e-6 * max(1.0, ratio):
            raise ParameterError("timestep", f"control period {control_period:g} s "
                                 f"is not a whole number of MuJoCo steps of {self.timestep:g} s")
        return k
