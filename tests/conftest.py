"""Shared fixtures: the bundled KR 270 resource and the paper's square task."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stiffmill.adapters.resource_files import load_resource
from stiffmill.adapters.task_files import load_task

REPO = Path(__file__).resolve().parents[1]
SQUARE = REPO / "examples" / "square" / "task.json"
URDF = REPO / "adapters" / "robots" / "kuka_kr270_r2700_ultra" / "kr270_r2700_ultra.urdf"


@pytest.fixture(scope="session")
def resource():
    return load_resource()


@pytest.fixture(scope="session")
def robot(resource):
    return resource.robot


@pytest.fixture(scope="session")
def square():
    return load_task(SQUARE)


@pytest.fixture()
def rng():
    return np.random.default_rng(20170118)


@pytest.fixture(scope="session")
def urdf_text():
    return URDF.read_text(encoding="utf-8")


@pytest.fixture(scope="session")
def square_path():
    return SQUARE
