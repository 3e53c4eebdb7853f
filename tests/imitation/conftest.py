"""Fixtures for the pose-search tests: models, a demo descriptor and a Euclidean metric."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from teachbot.descriptor import describe
from teachbot.geometry import Pose, load_model
from teachbot.imitation import Grid

COARSE = Grid(step=0.04)


class EuclideanMetric:
    """Stand-in for teachbot.metrics' Euclidean baseline (tests must not depend on it)."""

    name = "euclidean"
    block_sizes = None

    def pairwise(self, A, B):
        return cdist(np.asarray(A), np.asarray(B))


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
