"""A scene being made by hand: the object moved, turned, tipped over and dropped by steps.

`SceneDraft` is what `teachbot scene new` edits with keys; it has no UI.  The reference
stands at the origin, gravity-aligned; every step keeps the object above the table
(z ≥ 0), and `drop` lowers it straight down until it rests on the reference or the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from teachbot.errors import InputError
from teachbot.geometry import ObjectModel, Pose, in_collision, load_model, min_height
from teachbot.scene import Placement, Scene

STEPS = (0.005, 0.01, 0.02, 0.05)  # metres per key press, chosen with the step keys
TURN_DEGREES = 15.0
DROP_RESOLUTION = 0.0005  # metres: how close above its support a dropped object stops
MAX_OFFSET = 2.0  # metres from the reference: farther is surely a slip of the finger


@dataclass
class SceneDraft:
    """The two models and the object's pose, changed step by step.

    Parameters
    ----------
    reference, object : str
        Model specs (``builtin:NAME`` or mesh paths).
    relation : str or None
        The relation the scene shows (saved in the file).
    name : str
        The scene's name.
    """

    reference: str
    object: str
    relation: str | None = None
    name: str = "new scene"
    pose: Pose | None = None  # default: standing on the table beside the reference
    step_index: int = 1

    def __post_init__(self) -> None:
        self.reference_model: ObjectModel = load_model(self.reference)
        self.object_model: ObjectModel = load_model(self.object)
        if self.pose is None:
            self.pose = self._beside()

    # ------------------------------------------------------------------ reading

    @property
    def step(self) -> float:
        return STEPS[self.step_index]

    def scene(self) -> Scene:
        """The scene as it stands (reference at the origin)."""
        return Scene(
            name=self.name,
            reference=Placement(self.reference, Pose.identity()),
            object=Placement(self.object, self.pose),
            relation=self.relation,
            source="teachbot scene new",
        )

    def _centre(self, pose: Pose) -> np.ndarray:
        return pose.apply(self.object_model.points).mean(axis=0)

    def _beside(self) -> Pose:
        """A first pose: standing on the table just beside the reference (+x)."""
        ref_hi = self.reference_model.bounds[1]
        obj_lo, obj_hi = self.object_model.bounds
        x = ref_hi[0] + 0.02 + (obj_hi[0] - obj_lo[0]) / 2 - (obj_hi[0] + obj_lo[0]) / 2
        return Pose(np.array([x, 0.0, -obj_lo[2]]), np.array([1.0, 0.0, 0.0, 0.0]))

    # ------------------------------------------------------------------ steps

    def _set(self, pose: Pose) -> None:
        # Never below the table; never absurdly far away.
        lowest = min_height(self.object_model, pose)
        if lowest < 0:
            pose = Pose(pose.translation + np.array([0.0, 0.0, -lowest]), pose.rotation)
        if np.linalg.norm(pose.translation[:2]) > MAX_OFFSET or pose.translation[2] > MAX_OFFSET:
            return
        self.pose = pose

    def move(self, dx: int = 0, dy: int = 0, dz: int = 0) -> None:
        """Move by whole steps along x, y (on the table's plane) and z (up)."""
        offset = self.step * np.array([dx, dy, dz], dtype=float)
        self._set(Pose(self.pose.translation + offset, self.pose.rotation))

    def _rotate(self, rotation: Rotation) -> None:
        centre = self._centre(self.pose)
        turn = rotation.as_matrix()
        matrix = turn @ self.pose.rotation_matrix
        translation = centre + turn @ (self.pose.translation - centre)
        self._set(Pose.from_rotation_matrix(matrix, translation))

    def turn(self, sign: int = 1) -> None:
        """Turn about the vertical through the object's centre (15° a press)."""
        self._rotate(Rotation.from_euler("z", sign * TURN_DEGREES, degrees=True))

    def tip(self, sign: int = 1) -> None:
        """Tip over by 90° about the horizontal x axis: standing → lying → upside down → …"""
        self._rotate(Rotation.from_euler("x", sign * 90.0, degrees=True))

    def change_step(self, sign: int) -> None:
        self.step_index = int(np.clip(self.step_index + sign, 0, len(STEPS) - 1))

    def drop(self) -> None:
        """Lower the object straight down until it rests on the reference or the table.

        Raises
        ------
        InputError
            When the object already cuts into the reference (move it out first).
        """
        origin = Pose.identity()

        def lowered(dz: float) -> Pose:
            return Pose(self.pose.translation - np.array([0.0, 0.0, dz]), self.pose.rotation)

        if in_collision(self.reference_model, origin, self.object_model, self.pose):
            raise InputError("the object cuts into the reference: move it out, then drop it")
        # The table bounds the fall; bisect for the lowest pose clear of the reference.
        low, high = 0.0, max(0.0, min_height(self.object_model, self.pose))
        if not in_collision(self.reference_model, origin, self.object_model, lowered(high)):
            self.pose = lowered(high)
            return
        while high - low > DROP_RESOLUTION:
            middle = (low + high) / 2
            if in_collision(self.reference_model, origin, self.object_model, lowered(middle)):
                high = middle
            else:
                low = middle
        self.pose = lowered(low)
