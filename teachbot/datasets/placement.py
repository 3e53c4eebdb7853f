"""Placing one object against another: rotations, dropping to contact, sliding to contact.

The reference object sits at the origin of the frame the search works in (optionally with a
rotation of its own); the object's pose is a rotation matrix ``R`` and translation ``t``.
Contact is found with python-fcl: step until the meshes touch, then bisect, then back off by
a small gap (surface contact counts as a collision, so every result is strictly apart).
"""

from __future__ import annotations

import fcl
import numpy as np

from teachbot.geometry import ObjectModel, tilt_degrees

STEP = 0.005  # coarse search step (m): thinner than any wall of the household library
BISECTIONS = 8  # 5 mm / 2^8 ≈ 0.02 mm


def yaw_matrix(angle: float) -> np.ndarray:
    """Rotation about the gravity (z) axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` (rad) about a unit ``axis`` (Rodrigues)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def tilt_matrix(angle: float, azimuth: float) -> np.ndarray:
    """Tilt the z axis by ``angle`` (rad) so that an object's top moves toward ``azimuth``."""
    toward = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    return axis_angle_matrix(np.cross([0.0, 0.0, 1.0], toward), angle)


def small_rotation(rng: np.random.Generator, sigma_deg: float) -> np.ndarray:
    """A random rotation about a random axis with a normally distributed angle."""
    axis = rng.normal(size=3)
    return axis_angle_matrix(axis, np.radians(rng.normal(0.0, sigma_deg)))


def tilt_of(rotation: np.ndarray) -> float:
    """Angle (degrees) between the object's own z axis and the world's up direction."""
    return float(tilt_degrees(rotation))


class ContactSearch:
    """Collision queries between a fixed reference object and a moving object.

    Parameters
    ----------
    reference, obj : ObjectModel
    reference_rotation : (3, 3) array, optional
        The reference's rotation in the search frame (identity: upright at the origin).
    table : float or None
        Height of the table plane; the object's lowest point is kept at or above it.
    """

    def __init__(
        self,
        reference: ObjectModel,
        obj: ObjectModel,
        reference_rotation: np.ndarray | None = None,
        table: float | None = 0.0,
    ) -> None:
        rotation = np.eye(3) if reference_rotation is None else np.asarray(reference_rotation)
        self._reference = fcl.CollisionObject(reference.bvh, fcl.Transform(rotation, np.zeros(3)))
        self._object = fcl.CollisionObject(obj.bvh, fcl.Transform())
        self._vertices = np.asarray(obj.mesh.vertices, dtype=float)
        self.table = table

    def _move(self, rotation: np.ndarray, translation: np.ndarray) -> None:
        self._object.setTransform(fcl.Transform(rotation, np.asarray(translation, dtype=float)))

    def lowest(self, rotation: np.ndarray) -> float:
        """Lowest z of the object's mesh under ``rotation`` (no translation)."""
        return float((self._vertices @ rotation[2]).min())

    def below_table(self, rotation: np.ndarray, translation: np.ndarray) -> bool:
        return self.table is not None and self.lowest(rotation) + translation[2] < self.table

    def collides(self, rotation: np.ndarray, translation: np.ndarray) -> bool:
        """True when the object intersects the reference or sinks below the table."""
        if self.below_table(rotation, translation):
            return True
        self._move(rotation, translation)
        return (
            fcl.collide(
                self._reference, self._object, fcl.CollisionRequest(), fcl.CollisionResult()
            )
            > 0
        )

    def distance(self, rotation: np.ndarray, translation: np.ndarray) -> float:
        """Minimum distance between the meshes (≤ 0 when they intersect)."""
        self._move(rotation, translation)
        return float(
            fcl.distance(self._reference, self._object, fcl.DistanceRequest(), fcl.DistanceResult())
        )

    def nearest_points(
        self, rotation: np.ndarray, translation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The closest points (on the reference, on the object) of the two meshes."""
        self._move(rotation, translation)
        result = fcl.DistanceResult()
        fcl.distance(
            self._reference, self._object, fcl.DistanceRequest(enable_nearest_points=True), result
        )
        return np.asarray(result.nearest_points[0]), np.asarray(result.nearest_points[1])

    def _bisect(self, rotation, free: np.ndarray, blocked: np.ndarray) -> np.ndarray:
        for _ in range(BISECTIONS):
            middle = (free + blocked) / 2
            if self.collides(rotation, middle):
                blocked = middle
            else:
                free = middle
        return free

    def move_to_contact(
        self,
        rotation: np.ndarray,
        start: np.ndarray,
        direction: np.ndarray,
        max_distance: float,
        gap: float,
    ) -> tuple[np.ndarray, bool] | None:
        """Move the object from ``start`` along ``direction`` until it touches something.

        Returns
        -------
        (translation, touched) or None
            The last free translation backed off by ``gap`` along the way it came, and
            whether it stopped on contact (``False``: it went ``max_distance`` freely).
            ``None`` when the start itself is not free.
        """
        start = np.asarray(start, dtype=float)
        direction = np.asarray(direction, dtype=float)
        direction = direction / np.linalg.norm(direction)
        if self.collides(rotation, start):
            return None
        travelled, here = 0.0, start
        while travelled < max_distance:
            step = min(STEP, max_distance - travelled)
            nxt = here + direction * step
            if self.collides(rotation, nxt):
                contact = self._bisect(rotation, here, nxt)
                backed = contact - direction * gap
                if self.collides(rotation, backed):
                    backed = contact
                return backed, True
            here, travelled = nxt, travelled + step
        return here, False

    def drop(
        self, rotation: np.ndarray, xy: np.ndarray, start_height: float, gap: float
    ) -> tuple[np.ndarray, str] | None:
        """Lower the object from ``start_height`` (of its lowest point) until it rests.

        Returns
        -------
        (translation, support) or None
            ``support`` is ``"reference"`` or ``"table"``.  ``None`` when the start is blocked.
        """
        low = self.lowest(rotation)
        start = np.array([xy[0], xy[1], start_height - low])
        floor = (self.table if self.table is not None else -10.0) + gap - low
        result = self.move_to_contact(
            rotation, start, np.array([0.0, 0.0, -1.0]), start[2] - floor, gap
        )
        if result is None:
            return None
        translation, touched = result
        if not touched:
            return translation, "table"
        # Touching the table stops the descent too; tell the two apart by the mesh distance.
        if self.table is not None and low + translation[2] <= self.table + gap + 1e-4:
            if self.distance(rotation, translation) > 2 * gap + 1e-3:
                return translation, "table"
        return translation, "reference"
