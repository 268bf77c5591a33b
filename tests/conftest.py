from pathlib import Path

import numpy as np
import pytest

from hybrid_impedance.config import load_config
from hybrid_impedance.model import load_urdf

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
