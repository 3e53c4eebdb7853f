"""Independent measurements of a scene, in its reference object's gravity-aligned frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from teachbot.geometry import distance, yaw_rotation


@dataclass
class Measured:
    ref: np.ndarray  # reference mesh vertices
    obj: np.ndarray  # object mesh vertices
    obj_points: np.ndarray  # object surface samples
    centroid: np.ndarray  # object surface centroid
    tilt: float  # degrees between the object's own z axis and up
    gap: float  # mesh distance
    depth_below_rim: float  # how far a drop from above the reference's middle falls

    @property
    def table(self) -> float:
        return float(self.ref[:, 2].min())

    @property
    def rim(self) -> float:
        return float(self.ref[:, 2].max())

    @property
    def open_top(self) -> bool:
        """Whether the reference is open at the top (a straight drop from above its middle
        falls well below its rim)."""
        return self.depth_below_rim > 0.02

    @property
    def lowest(self) -> np.ndarray:
        return self.obj[np.argmin(self.obj[:, 2])]


def measure(scene) -> Measured:
    ref_model, obj_model = scene.reference_model(), scene.object_model()
    origin = scene.reference.pose.translation
    to_frame = yaw_rotation(_heading(scene.reference.pose.rotation_matrix)).T

    def frame(points):
        return (points - origin) @ to_frame.T

    obj_points = frame(scene.object.pose.apply(obj_model.points))
    axis = scene.object.pose.rotation_matrix[:, 2]
    ref = frame(scene.reference.pose.apply(ref_model.mesh.vertices))
    # The reference as it lies in the scene (on its side or upside down in some scenes).
    posed_ref = trimesh.Trimesh(ref, ref_model.mesh.faces, process=False)
    return Measured(
        ref=ref,
        obj=frame(scene.object.pose.apply(obj_model.mesh.vertices)),
        obj_points=obj_points,
        centroid=obj_points.mean(axis=0),
        tilt=float(np.degrees(np.arccos(np.clip(axis[2], -1, 1)))),
        gap=distance(ref_model, scene.reference.pose, obj_model, scene.object.pose),
        depth_below_rim=_drop_depth(posed_ref),
    )


def _heading(rotation: np.ndarray) -> float:
    """The yaw of the reference's first horizontal axis: the frame in which a box-shaped
    reference is axis-aligned, upright or lying on its side."""
    for axis in rotation.T:
        if np.hypot(axis[0], axis[1]) > 0.7:
            return float(np.arctan2(axis[1], axis[0]))
    raise AssertionError("the reference has no horizontal axis")


def _drop_depth(mesh) -> float:
    top = float(mesh.vertices[:, 2].max())
    centre = (mesh.bounds[0] + mesh.bounds[1]) / 2
    hits, _, _ = mesh.ray.intersects_location([[centre[0], centre[1], top + 0.1]], [[0, 0, -1.0]])
    return top - float(hits[:, 2].max()) if len(hits) else float("inf")


def inside_hull(hull_points: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Which 2-D queries lie in the convex hull of the 2-D hull_points."""
    flat = np.unique(np.round(hull_points[:, :2], 9), axis=0)
    corners = flat[ConvexHull(flat).vertices]  # counter-clockwise
    edges = np.roll(corners, -1, axis=0) - corners
    rel = np.atleast_2d(queries)[:, None, :2] - corners[None]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    return np.all(cross >= 0.0, axis=1)


def top_corners(ref: np.ndarray) -> np.ndarray:
    """The four corners of a box-shaped reference's top face."""
    lo, hi = ref[:, :2].min(axis=0), ref[:, :2].max(axis=0)
    return np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
