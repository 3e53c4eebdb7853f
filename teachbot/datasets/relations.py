"""The relations' names and the geometric checks that tell them apart.

`classify_relation` measures a scene (in the gravity-aligned frame of its reference object)
and names the relation it shows, or ``None``.  The synthetic generator accepts a scene only
when these checks name the relation it meant to make; imitation results are judged with them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from teachbot.datasets import polygons
from teachbot.datasets.analysis import ModelInfo, model_info, posed_info
from teachbot.datasets.placement import ContactSearch, tilt_of
from teachbot.geometry import ObjectModel, yaw_rotation

BASE_RELATIONS: tuple[str, ...] = (
    "on_top",  # standing on the reference's top face, fully supported
    "on_top_corner",  # standing on the top face over one of its corners
    "inside",  # upright in the reference's cavity
    "inside_inclined",  # in the cavity, tilted and leaning on the container
    "next_to",  # upright on the table, close beside the reference
    "inclined",  # foot on the table, leaning on the reference
)
HELD_OUT_RELATIONS: tuple[str, ...] = (
    "lying_on_top",  # on its side on the top face
    "upside_down_on_top",  # upside down on the top face
    "next_to_far",  # upright on the table, 12–40 cm from the reference
    "over_the_edge",  # on the top face, hanging over one of its edges
    "lying_next_to",  # on its side on the table beside the reference
)
RELATIONS: tuple[str, ...] = BASE_RELATIONS + HELD_OUT_RELATIONS

UPRIGHT_MAX = 15.0  # degrees of tilt still counted as upright
INCLINED_MIN = 12.0  # degrees of tilt that count as leaning
INCLINED_MAX = 85.0
LYING = (60.0, 120.0)
LYING_INSIDE = (75.0, 105.0)  # lying in a container (a bottle in a drawer) is inside too
UPSIDE_DOWN_MIN = 150.0
TOUCH = 0.006  # a leaning object is this close to what it leans on (m)
LEAN = 0.010  # ... measured on surface samples away from its foot (sampling adds a few mm)
LEAN_SAMPLES = 2500  # object surface samples used for that
FOOT_DEPTH = 0.5  # a leaning object's foot is in the lower half of the cavity
FOOT = 0.02  # the part of an object within this of its lowest point is its foot (m)
REST = 0.012  # a resting object's lowest point is this close to its support (m)
NEAR = 0.10  # "next to": gap between the meshes at most this (m)
FAR = (0.12, 0.40)  # "next to, far": gap within this range (m)
EDGE_OVERHANG = 0.15  # fraction of the footprint beyond the top face for "over the edge"
CORNER_MARGIN = 0.003  # a corner is covered when it lies this far inside the footprint
SMALL_REFERENCE_TILT = 20.0  # degrees; a reference tilted less is judged in its own frame


@dataclass
class PlacementFacts:
    """What `classify_relation` measures about a placement (reference frame, metres/degrees)."""

    reference: ModelInfo
    tilt: float
    lowest: float
    lowest_xy: np.ndarray
    table: float
    centroid: np.ndarray
    footprint: np.ndarray
    gap: float
    _lean: tuple = field(repr=False, compare=False)

    @cached_property
    def lean_gap(self) -> float:
        """How close the object comes to the reference away from its foot (see `_lean_gap`)."""
        return _lean_gap(self.reference, *self._lean)

    @property
    def covered_corners(self) -> int:
        corners = self.reference.corners
        if len(corners) == 0:
            return 0
        return int(polygons.contains(self.footprint, corners, CORNER_MARGIN).sum())

    @property
    def overhang(self) -> float:
        return polygons.outside_fraction(self.footprint, self.reference.top_polygon)


def placement_facts(
    reference: ModelInfo,
    obj: ModelInfo,
    rotation: np.ndarray,
    translation: np.ndarray,
    search: ContactSearch | None = None,
) -> PlacementFacts:
    """Measure an object posed by (``rotation``, ``translation``) against an upright reference
    standing at the origin of the same frame."""
    posed = obj.vertices @ rotation.T + translation
    lowest_index = int(np.argmin(posed[:, 2]))
    if search is None:
        search = ContactSearch(reference.model, obj.model)
    return PlacementFacts(
        reference=reference,
        tilt=tilt_of(rotation),
        lowest=float(posed[lowest_index, 2]),
        lowest_xy=posed[lowest_index, :2],
        table=float(reference.vertices[:, 2].min()),
        centroid=rotation @ obj.centroid + translation,
        footprint=polygons.convex_hull(posed[:, :2]),
        gap=search.distance(rotation, translation),
        _lean=(obj, rotation, translation, posed[lowest_index]),
    )


def _lean_gap(
    reference: ModelInfo,
    obj: ModelInfo,
    rotation: np.ndarray,
    translation: np.ndarray,
    foot: np.ndarray,
) -> float:
    """How close the object comes to the reference away from its foot (m).

    A tilted object stands only when something holds it up besides its lowest point: this
    is the distance from the object's surface samples more than `FOOT` from that point to
    the reference's surface samples (their spacing is a few millimetres).
    """
    points = obj.model.points[:LEAN_SAMPLES] @ rotation.T + translation  # a random subset
    upper = points[np.linalg.norm(points - foot, axis=1) > FOOT]
    if len(upper) == 0:
        return float("inf")
    distances, _ = reference.model.surface_tree.query(upper, k=1, distance_upper_bound=2 * LEAN)
    return float(np.min(distances))


def relation_from_facts(facts: PlacementFacts) -> str | None:
    """Name the relation a measured placement shows, or ``None`` when it shows none of them."""
    ref = facts.reference
    if facts.gap <= 0.0:
        return None  # intersecting: no physical relation
    centre_xy = facts.centroid[:2][None]
    cavity = ref.cavity
    if (
        cavity is not None
        and facts.lowest < cavity.rim - 0.005
        and facts.lowest > facts.table - 0.002
    ):
        if polygons.contains(cavity.opening, facts.lowest_xy[None], -0.003)[0]:
            centroid_inside = bool(polygons.contains(cavity.opening, centre_xy)[0]) and (
                facts.centroid[2] < cavity.rim
            )
            lying = LYING_INSIDE[0] <= facts.tilt <= LYING_INSIDE[1]
            if centroid_inside and (facts.tilt <= UPRIGHT_MAX or lying):
                return "inside"
            deep = facts.lowest <= cavity.floor + FOOT_DEPTH * cavity.depth  # not wedged in the rim
            if (
                facts.tilt >= INCLINED_MIN
                and facts.gap <= TOUCH
                and deep
                and facts.lean_gap <= LEAN
            ):
                return "inside_inclined"
            return None
    if cavity is not None and covers_opening(facts):
        # a lid on its box, a plate on a bowl: resting on the rim, over the opening
        resting = facts.gap <= REST and facts.centroid[2] > cavity.rim
        return "on_top" if resting and facts.tilt <= UPRIGHT_MAX else None
    on_top_face = ref.top - 0.004 <= facts.lowest <= ref.top + REST
    if ref.flat_top and on_top_face and polygons.contains(ref.top_polygon, centre_xy)[0]:
        if facts.tilt >= UPSIDE_DOWN_MIN:
            return "upside_down_on_top"
        if LYING[0] <= facts.tilt <= LYING[1]:
            return "lying_on_top"
        if facts.tilt <= UPRIGHT_MAX:
            covered = facts.covered_corners
            if covered == 1:
                return "on_top_corner"
            if covered >= 2 or facts.overhang >= EDGE_OVERHANG:
                return "over_the_edge"
            return "on_top"
        return None
    if facts.lowest <= facts.table + REST:
        leaning = facts.gap <= TOUCH and facts.lean_gap <= LEAN
        if leaning and INCLINED_MIN <= facts.tilt <= INCLINED_MAX:
            return "inclined"
        if LYING[0] <= facts.tilt <= LYING[1] and facts.gap <= NEAR:
            return "lying_next_to"
        if facts.tilt <= UPRIGHT_MAX and not polygons.contains(ref.footprint, centre_xy)[0]:
            if facts.gap <= NEAR:
                return "next_to"
            if FAR[0] <= facts.gap <= FAR[1]:
                return "next_to_far"
    return None


def covers_opening(facts: PlacementFacts, margin: float = 0.003) -> bool:
    """Whether the object's footprint spans the whole opening of the reference's cavity."""
    cavity = facts.reference.cavity
    return cavity is not None and bool(
        polygons.contains(facts.footprint, cavity.opening, margin).all()
    )


def reference_tilt(scene) -> np.ndarray | None:
    """The reference's own rotation in its gravity-aligned frame (3 × 3, a pure tilt) when it
    lies or leans in ``scene``; None when it stands, within `SMALL_REFERENCE_TILT`."""
    frame = yaw_rotation(scene.reference.pose.yaw())
    tilt = frame.T @ scene.reference.pose.rotation_matrix
    degrees = np.degrees(np.arccos(np.clip((np.trace(tilt) - 1) / 2, -1.0, 1.0)))
    return None if degrees <= SMALL_REFERENCE_TILT else tilt


def classify_relation(scene) -> str | None:
    """The relation a scene shows by the generator's geometric checks, or ``None``.

    Parameters
    ----------
    scene : teachbot.scene.Scene

    Returns
    -------
    str or None
        One of `RELATIONS`.
    """
    reference_model = scene.reference_model()
    object_model = scene.object_model()
    tilt = reference_tilt(scene)
    if tilt is None:
        # A few degrees (perception noise in recorded data): judge in the reference's own
        # frame, where its top and cavity are where the model has them.
        relative = scene.reference.pose.inverse().compose(scene.object.pose)
        ref_info = model_info(reference_model)
        search = ContactSearch(reference_model, object_model)
    else:
        relative = scene.relative_pose()
        ref_info = posed_info(reference_model, tilt)
        search = ContactSearch(ref_info.model, object_model)
    facts = placement_facts(
        ref_info, model_info(object_model), relative.rotation_matrix, relative.translation, search
    )
    return relation_from_facts(facts)


def classify_pose(reference_model: ObjectModel, object_model: ObjectModel, pose) -> str | None:
    """The relation shown by ``object_model`` at ``pose`` (a `teachbot.geometry.Pose`) relative
    to ``reference_model`` standing upright at the origin (as pose search returns them)."""
    ref_info = model_info(reference_model)
    facts = placement_facts(
        ref_info,
        model_info(object_model),
        pose.rotation_matrix,
        pose.translation,
        ContactSearch(reference_model, object_model),
    )
    return relation_from_facts(facts)
