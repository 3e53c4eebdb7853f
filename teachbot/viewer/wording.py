"""A scene in the words a teacher uses: how the object is tilted, how far apart the two are.

The text cards of `teachbot teach` show these next to the pictures, so that a scene can be
judged over SSH without a browser: "lying", "upside down", "resting on the box, touching"…
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teachbot.geometry import distance
from teachbot.scene import Scene

STANDING_DEGREES = 10.0  # within this of upright: standing
LYING_DEGREES = 15.0  # within this of 90°: lying on its side
UPSIDE_DOWN_DEGREES = 170.0
TOUCHING_METRES = 0.005  # surfaces this close count as touching
CONTAINER_METRES = 0.04  # a reference this tall may hold an object inside it


def tilt_words(degrees: float) -> str:
    """``standing`` / ``leaning 30°`` / ``lying`` / ``upside down`` / ``tipped over 130°``."""
    degrees = float(degrees)
    if degrees <= STANDING_DEGREES:
        return "standing"
    if abs(degrees - 90.0) <= LYING_DEGREES:
        return "lying"
    if degrees >= UPSIDE_DOWN_DEGREES:
        return "upside down"
    if degrees < 90.0:
        return f"leaning {degrees:.0f}°"
    return f"tipped over {degrees:.0f}°"


def gap_words(gap: float, resting: bool, inside: bool, reference: str) -> str:
    """How the object relates to the reference by contact: resting on, touching, N cm apart."""
    if inside:
        return f"inside the {reference}"
    if gap <= TOUCHING_METRES:
        return f"resting on the {reference}" if resting else f"touching the {reference}"
    if gap >= 0.01:
        return f"{gap * 100:.0f} cm from the {reference}"
    return f"{gap * 1000:.0f} mm from the {reference}"


@dataclass(frozen=True)
class SceneWords:
    """A scene described for a person.

    Attributes
    ----------
    tilt_degrees : float
        The object's tilt from upright.
    tilt : str
        `tilt_words` of it.
    gap : float
        Distance between the two surfaces (m; 0 when they touch or intersect).
    contact : str
        `gap_words`: resting on / touching / inside / N cm from the reference.
    """

    tilt_degrees: float
    tilt: str
    gap: float
    contact: str


def describe_in_words(scene: Scene, reference_name: str) -> SceneWords:
    """The object's tilt and its contact with the reference, in words.

    Parameters
    ----------
    scene : Scene
    reference_name : str
        How the reference object is called in the text (``box``).
    """
    ref_model, obj_model = scene.reference_model(), scene.object_model()
    ref_pose, obj_pose = scene.reference.pose, scene.object.pose
    gap = max(0.0, distance(ref_model, ref_pose, obj_model, obj_pose))
    ref_vertices = ref_pose.apply(np.asarray(ref_model.mesh.vertices))
    obj_vertices = obj_pose.apply(np.asarray(obj_model.mesh.vertices))
    ref_lo, ref_hi = ref_vertices.min(axis=0), ref_vertices.max(axis=0)
    centre = obj_vertices.mean(axis=0)
    over = bool(np.all(centre[:2] >= ref_lo[:2]) and np.all(centre[:2] <= ref_hi[:2]))
    height = ref_hi[2] - ref_lo[2]
    lowest = obj_vertices[:, 2].min()
    # Inside: deep in a container (plates and boards are too shallow to hold anything in).
    inside = over and height >= CONTAINER_METRES and lowest < ref_hi[2] - 0.3 * height
    # Resting on: over the reference, touching it, and off the table.
    resting = over and lowest > ref_lo[2] + 0.002
    tilt = scene.object_tilt()
    return SceneWords(tilt, tilt_words(tilt), gap, gap_words(gap, resting, inside, reference_name))
