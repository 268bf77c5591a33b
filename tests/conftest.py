from pathlib import Path

import numpy as np
import pytest

from hybrid_impedance.robot import load_urdf
from hybrid_impedance.schema.config import load_config

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
PUMA = ROOT / "urdf" / "puma560_2dof.urdf"


@pytest.fixture(scope="session")
def paper_cfg():
    return load_config(PAPER)


@pytest.fixture()
def puma():
    return load_urdf(PUMA, "tool")


@pytest.fixture()
def rng():
    return np.random.default_rng(1234)


CONFIGS = ROOT / "configs"
UR5_WALL = CONFIGS / "ur5_wall.yaml"
PANDA_WALL = CONFIGS / "panda_wall.yaml"
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


@pytest.fixture(scope="session")
def ur5():
    from hybrid_impedance.robot import example_robot_data_path

    return load_urdf(example_robot_data_path("ur_description/urdf/ur5_robot.urdf"), "tool0")


@pytest.fixture(scope="session")
def panda():
    from hybrid_impedance.robot import example_robot_data_path

    return load_urdf(example_robot_data_path("panda_description/urdf/panda.urdf"),
                     "panda_hand_tcp", locked_joints=PANDA_FINGERS)


@pytest.fixture(params=["ur5", "panda"])
def arm(request):
    """A 6-DOF and a 7-DOF arm from example-robot-data."""
    return request.getfixturevalue(request.param)


def short_case(path, case: str, duration: float | None = None, **overrides):
    """A case of a shipped config, with overrides merged into the base (recursively)."""
    import copy

    import yaml

    from hybrid_impedance.schema.config import parse_config

    raw = yaml.safe_load(path.read_text())

    def merge(a, b):
        for k, v in b.items():
            if isinstance(v, dict) and isinstance(a.get(k), dict):
                merge(a[k], v)
            else:
                a[k] = copy.deepcopy(v)

    merge(raw, overrides)
    if duration is not None:
        raw["simulation"]["duration"] = duration
    return parse_config(raw, path.parent, name=path.stem).cases[case]
