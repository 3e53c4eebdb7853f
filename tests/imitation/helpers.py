"""Helpers shared by the pose-search tests (imported as tests.imitation.helpers)."""

from __future__ import annotations

import fcl
import numpy as np
from scipy.spatial.distance import cdist

from teachbot.geometry import Pose
from teachbot.imitation import Grid

COARSE = Grid(step=0.04)


class EuclideanMetric:
    """Stand-in for teachbot.metrics' Euclidean baseline (tests must not depend on it)."""

    name = "euclidean"
    block_sizes = None

    def pairwise(self, A, B):
        return cdist(np.asarray(A), np.asarray(B))


def fcl_collide(mesh_a, pose_a: Pose, mesh_b, pose_b: Pose) -> bool:
    """A collision check built from scratch (not through teachbot.geometry)."""

    def obj(mesh, pose):
        bvh = fcl.BVHModel()
        bvh.beginModel(len(mesh.vertices), len(mesh.faces))
        bvh.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int32))
        bvh.endModel()
        return fcl.CollisionObject(bvh, fcl.Transform(pose.rotation_matrix, pose.translation))

    request, result = fcl.CollisionRequest(), fcl.CollisionResult()
    return fcl.collide(obj(mesh_a, pose_a), obj(mesh_b, pose_b), request, result) > 0
