"""Fixtures for the pose-search tests: models, a demo descriptor and a Euclidean metric."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.descriptor import describe
from teachbot.geometry import Pose, load_model
from teachbot.scene import Placement, Scene, save_scene
from tests.imitation.helpers import EuclideanMetric


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a pose-search test of minutes; runs with -m slow")


def pytest_collection_modifyitems(config, items):
    """Slow tests run only when asked for (``-m slow``)."""
    if "slow" in (config.getoption("-m") or ""):
        return
    skip = pytest.mark.skip(reason="slow: run with -m slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def euclidean():
    return EuclideanMetric()


@pytest.fixture(scope="session")
def box():
    return load_model("builtin:box")


@pytest.fixture(scope="session")
def cylinder():
    return load_model("builtin:cylinder")


@pytest.fixture(scope="session")
def on_top_descriptor(box, cylinder):
    """The cylinder standing on the middle of the box."""
    pose = Pose(np.array([0.0, 0.0, 0.10]), np.array([1.0, 0.0, 0.0, 0.0]))
    return describe(box.downsampled(0.03), pose.apply(cylinder.downsampled(0.03)))[None]


@pytest.fixture()
def demo(tmp_path):
    """A scene file: the cylinder standing on the built-in box ("on_top")."""
    scene = Scene(
        "demo",
        Placement("builtin:box", Pose()),
        Placement("builtin:cylinder", Pose(np.array([0.0, 0.0, 0.101]))),
        relation="on_top",
    )
    return save_scene(scene, tmp_path / "demo.json")
