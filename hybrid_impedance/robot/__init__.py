"""The arm: a URDF read and checked (:mod:`.urdf`), loaded into Pinocchio (:mod:`.model`).

:class:`RobotModel` computes M, C q̇ + g, the tool Jacobian and J̇ q̇ for a state,
as a :class:`KinematicState` with its kinematics already computed. This layer
imports nothing of the package but :mod:`hybrid_impedance.errors`,
:mod:`hybrid_impedance.cache` and :mod:`hybrid_impedance.kernels`.
"""

from .model import Friction, KinematicState, RobotModel
from .urdf import UrdfSource, example_robot_data_dir, example_robot_data_path, load_urdf

__all__ = ["Friction", "KinematicState", "RobotModel", "UrdfSource", "example_robot_data_dir",
           "example_robot_data_path", "load_urdf"]
