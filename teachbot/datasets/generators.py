"""One generator per relation: where to put an object relative to a reference object.

Each generator works in the reference's frame (reference upright at the origin, the table at
z = 0), draws its randomness from a `numpy.random.Generator`, and returns the object's pose
(rotation matrix, translation) or ``None`` when it could not realise the relation for this
pair this time.  Every returned pose is collision-free, physically supported and checked by
`teachbot.datasets.relations.relation_from_facts` to show the intended relation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from teachbot.datasets import polygons
from teachbot.datasets.analysis import Cavity, ModelInfo
from teachbot.datasets.objects import BOTTLE, BOX, CONTAINER, CYLINDER, FLAT, UTENSIL, object_kind
from teachbot.datasets.placement import ContactSearch, small_rotation, tilt_matrix, yaw_matrix
from teachbot.datasets.relations import placement_facts, relation_from_facts

NOISE_DEG = 2.0  # perception-like rotation noise (standard deviation, degrees)
JITTER = 0.003  # perception-like position noise (standard deviation, metres)
FULLY_SUPPORTED = ("on_top", "lying_on_top", "upside_down_on_top")  # no jitter over the edge
ATTEMPTS = 12  # tries per call before giving up on a pair

LIE_X = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # 90° about x
LIE_Y = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # 90° about y
UPSIDE_DOWN = np.diag([1.0, -1.0, -1.0])  # 180° about x

PlacedPose = tuple[np.ndarray, np.ndarray]  # (rotation matrix, translation)


def infer_kind(info: ModelInfo) -> str:
    """The library kind of a model, guessed from its shape when it is not in the library."""
    kind = object_kind(info.name)
    if kind is not None:
        return kind
    extents = np.ptp(info.vertices, axis=0)
    if info.cavity is not None:
        return CONTAINER
    if extents[2] < 0.04 and min(extents[:2]) > 0.08:
        return FLAT
    if max(extents[:2]) < 0.03 and extents[2] > 3 * max(extents[:2]):
        return UTENSIL
    if info.flat_top and len(info.corners) >= 4:
        return BOX
    return CYLINDER if extents[2] < 0.15 else BOTTLE


def _footprint(info: ModelInfo, rotation: np.ndarray) -> np.ndarray:
    return polygons.convex_hull(info.vertices @ rotation[:2].T)


def _extents(polygon: np.ndarray) -> np.ndarray:
    return np.sort(np.ptp(polygon, axis=0))


def _principal_yaw(polygon: np.ndarray) -> float:
    edges = np.roll(polygon, -1, axis=0) - polygon
    longest = edges[np.argmax(np.linalg.norm(edges, axis=1))]
    return float(np.arctan2(longest[1], longest[0]))


def _fits(outer: np.ndarray, inner: np.ndarray, margin: float) -> bool:
    return bool(np.all(_extents(inner) <= _extents(outer) - 2 * margin))


def _lying_rotation(rng: np.random.Generator, kind: str) -> np.ndarray:
    return LIE_X if kind == UTENSIL or rng.random() < 0.5 else LIE_Y


def _verify(
    relation: str,
    ref: ModelInfo,
    obj: ModelInfo,
    rotation: np.ndarray,
    translation: np.ndarray,
    search: ContactSearch,
) -> bool:
    if search.collides(rotation, translation):
        return False
    return relation_from_facts(placement_facts(ref, obj, rotation, translation, search)) == relation


def _jittered(
    rng: np.random.Generator,
    relation: str,
    ref: ModelInfo,
    obj: ModelInfo,
    rotation: np.ndarray,
    translation: np.ndarray,
    search: ContactSearch,
) -> PlacedPose:
    """Add a few millimetres of horizontal position noise when that keeps the relation."""
    moved = translation + np.array([*rng.normal(0.0, JITTER, 2), 0.0])
    if _verify(relation, ref, obj, rotation, moved, search):
        return rotation, moved
    return rotation, translation


# --------------------------------------------------------------------------- on the top face


def _on_top_face(
    rng: np.random.Generator,
    ref: ModelInfo,
    obj: ModelInfo,
    search: ContactSearch,
    base: np.ndarray,
    margin: float = 0.004,
) -> PlacedPose | None:
    """Rest the object (in orientation ``base``) fully on the reference's top face."""
    top = ref.top_polygon
    aligned = _principal_yaw(top)
    for attempt in range(ATTEMPTS):
        if attempt % 2:
            yaw = aligned + rng.integers(4) * np.pi / 2 + rng.normal(0.0, 0.12)
        else:
            yaw = rng.uniform(0.0, 2 * np.pi)
        rotation = small_rotation(rng, NOISE_DEG) @ yaw_matrix(yaw) @ base
        footprint = _footprint(obj, rotation)
        low = top.min(axis=0) - footprint.min(axis=0) + margin
        high = top.max(axis=0) - footprint.max(axis=0) - margin
        if np.any(low > high):
            continue
        xy = rng.uniform(low, high)
        if not polygons.contains(top, footprint + xy, margin).all():
            continue
        dropped = search.drop(rotation, xy, ref.top + 0.02, rng.uniform(0.0005, 0.004))
        if dropped is not None and dropped[1] == "reference":
            return rotation, dropped[0]
    return None


def _at_the_rim(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch, corner: bool
) -> PlacedPose | None:
    """Rest the object on the top face over a corner, or over the middle of an edge."""
    top = ref.top_polygon
    corners = ref.corners
    if len(corners) < 3:
        return None
    top_centre = polygons.centroid(top)
    for _ in range(ATTEMPTS * 2):
        rotation = small_rotation(rng, NOISE_DEG) @ yaw_matrix(rng.uniform(0.0, 2 * np.pi))
        footprint = _footprint(obj, rotation)
        centre_offset = (rotation @ obj.centroid)[:2]
        size = float(np.min(_extents(footprint)))
        if corner:
            anchor = corners[rng.integers(len(corners))]
            inward = top_centre - anchor
            inward /= np.linalg.norm(inward)
            side = np.array([-inward[1], inward[0]])
            target = (
                anchor + inward * rng.uniform(0.1, 0.9) * size + side * rng.normal(0.0, 0.1) * size
            )
        else:
            i = rng.integers(len(corners))
            a, b = corners[i], corners[(i + 1) % len(corners)]
            edge = b - a
            inward = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            if np.dot(top_centre - a, inward) < 0:
                inward = -inward
            along = a + edge * rng.uniform(0.3, 0.7)
            target = along + inward * rng.uniform(0.06, 0.3) * size
        xy = target - centre_offset
        placed = footprint + xy
        covered = int(polygons.contains(placed, corners, 0.01).sum())
        near = int(polygons.contains(placed, corners, -0.005).sum())  # clear of the others
        if corner and (covered != 1 or near != 1):
            continue
        if not corner and (near or not 0.2 <= polygons.outside_fraction(placed, top) <= 0.45):
            continue
        if not polygons.contains(top, target[None], 0.01)[0]:
            continue  # the centre of mass must be well supported
        dropped = search.drop(rotation, xy, ref.top + 0.02, rng.uniform(0.0005, 0.004))
        if dropped is not None and dropped[1] == "reference":
            return rotation, dropped[0]
    return None


def _on_the_rim(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    """Rest the object on a container's rim, covering its opening (a lid on its box)."""
    opening = ref.cavity.opening
    aligned = _principal_yaw(ref.footprint)
    for attempt in range(ATTEMPTS):
        yaw = aligned + rng.integers(4) * np.pi / 2 + rng.normal(0.0, 0.08)
        if attempt % 2:
            yaw = rng.uniform(0.0, 2 * np.pi)
        rotation = small_rotation(rng, NOISE_DEG) @ yaw_matrix(yaw)
        footprint = _footprint(obj, rotation)
        low = opening.max(axis=0) - footprint.max(axis=0) + 0.004
        high = opening.min(axis=0) - footprint.min(axis=0) - 0.004
        if np.any(low > high):
            continue
        xy = rng.uniform(low, high)
        if not polygons.contains(footprint + xy, opening, 0.004).all():
            continue
        dropped = search.drop(rotation, xy, ref.top + 0.02, rng.uniform(0.0005, 0.004))
        if dropped is not None and dropped[1] == "reference":
            return rotation, dropped[0]
    return None


def on_top(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    if ref.cavity is not None:
        return _on_the_rim(rng, ref, obj, search)
    return _on_top_face(rng, ref, obj, search, np.eye(3))


def on_top_corner(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    return _at_the_rim(rng, ref, obj, search, corner=True)


def over_the_edge(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    return _at_the_rim(rng, ref, obj, search, corner=False)


def lying_on_top(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    return _on_top_face(rng, ref, obj, search, _lying_rotation(rng, infer_kind(obj)))


def upside_down_on_top(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    return _on_top_face(rng, ref, obj, search, UPSIDE_DOWN)


# --------------------------------------------------------------------------- inside


def inside(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    """Stand the object in the cavity (or lay it down, if it lies and fits so); standing, a
    third of the time a little tilted against the container's wall (a can in a pot)."""
    cavity = ref.cavity
    if cavity is None:
        return None
    for _ in range(ATTEMPTS):
        azimuth = rng.uniform(0.0, 2 * np.pi)
        kind = infer_kind(obj)
        lying = _lies(kind, obj) and _fits_inside(cavity, obj, LIE_X)
        if not (_standing_kinds(kind) and _fits_inside(cavity, obj, np.eye(3))):
            base = LIE_X if lying else np.eye(3)
        else:
            base = LIE_X if lying and rng.random() < 0.3 else np.eye(3)
        rotation = small_rotation(rng, NOISE_DEG) @ yaw_matrix(rng.uniform(0.0, 2 * np.pi)) @ base
        against_wall = base is not LIE_X and rng.random() < 1 / 3
        if against_wall:
            rotation = tilt_matrix(np.radians(rng.uniform(3.0, 9.0)), azimuth) @ rotation
        footprint = _footprint(obj, rotation)
        low = cavity.low.min(axis=0) - footprint.min(axis=0) + 0.003
        high = cavity.low.max(axis=0) - footprint.max(axis=0) - 0.003
        if np.any(low > high):
            continue
        xy = rng.uniform(low, high)
        if not polygons.contains(cavity.low, footprint + xy, 0.003).all():
            continue
        dropped = search.drop(rotation, xy, cavity.rim + 0.01, rng.uniform(0.0005, 0.004))
        if dropped is None or dropped[1] != "reference":
            continue
        if not against_wall:
            return rotation, dropped[0]
        toward = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
        slid = search.move_to_contact(rotation, dropped[0], toward, 0.3, rng.uniform(0.0003, 0.002))
        if slid is None or not slid[1]:
            continue
        settled = search.move_to_contact(
            rotation, slid[0], np.array([0.0, 0.0, -1.0]), 0.05, rng.uniform(0.0003, 0.002)
        )
        if settled is not None:
            return rotation, settled[0]
    return None


def inside_inclined(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    """Put the object's foot in the cavity and lean its top on the container."""
    cavity = ref.cavity
    if cavity is None:
        return None
    centre = polygons.centroid(cavity.low)
    reach = cavity.inner_radius
    # Steeper than this and the object wedges in the opening before its foot gets down.
    steepest = min(55.0, 0.95 * np.degrees(np.arctan2(2 * reach, cavity.depth)))
    for _ in range(ATTEMPTS):
        azimuth = rng.uniform(0.0, 2 * np.pi)
        toward = np.array([np.cos(azimuth), np.sin(azimuth)])
        rotation = (
            small_rotation(rng, NOISE_DEG)
            @ tilt_matrix(np.radians(rng.uniform(16.0, max(steepest, 20.0))), azimuth)
            @ yaw_matrix(rng.uniform(0.0, 2 * np.pi))
        )
        posed = obj.vertices @ rotation.T
        foot = posed[np.argmin(posed[:, 2]), :2]
        xy = centre - toward * rng.uniform(0.2, 0.8) * reach - foot
        dropped = search.drop(rotation, xy, cavity.rim + 0.005, rng.uniform(0.0005, 0.003))
        if dropped is None or dropped[1] != "reference":
            continue
        slid = search.move_to_contact(
            rotation, dropped[0], np.array([*toward, 0.0]), 0.3, rng.uniform(0.0003, 0.002)
        )
        if slid is None or not slid[1]:
            continue
        settled = search.move_to_contact(
            rotation, slid[0], np.array([0.0, 0.0, -1.0]), 0.05, rng.uniform(0.0003, 0.002)
        )
        if settled is None:
            continue
        return rotation, settled[0]
    return None


# --------------------------------------------------------------------------- on the table


def _beside(
    rng: np.random.Generator,
    ref: ModelInfo,
    obj: ModelInfo,
    search: ContactSearch,
    rotation: np.ndarray,
    gap: float,
) -> PlacedPose | None:
    """Stand the object on the table, slide it up to the reference, then back off by ``gap``."""
    azimuth = rng.uniform(0.0, 2 * np.pi)
    outward = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    side = np.array([-outward[1], outward[0], 0.0])
    reach = ref.radius + float(np.linalg.norm(obj.vertices @ rotation[:2].T, axis=1).max()) + 0.03
    start = outward * reach + side * rng.uniform(-0.8, 0.8) * ref.radius
    start[2] = rng.uniform(0.0005, 0.003) - search.lowest(rotation)
    slid = search.move_to_contact(rotation, start, -outward, reach + ref.radius, 0.0)
    if slid is None or not slid[1]:
        return None
    translation = slid[0] + outward * gap
    if search.collides(rotation, translation):
        return None
    return rotation, translation


def next_to(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    rotation = small_rotation(rng, NOISE_DEG) @ yaw_matrix(rng.uniform(0.0, 2 * np.pi))
    return _beside(rng, ref, obj, search, rotation, rng.uniform(0.001, 0.095))


def next_to_far(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    rotation = small_rotation(rng, NOISE_DEG) @ yaw_matrix(rng.uniform(0.0, 2 * np.pi))
    return _beside(rng, ref, obj, search, rotation, rng.uniform(0.15, 0.33))


def lying_next_to(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    base = _lying_rotation(rng, infer_kind(obj))
    rotation = small_rotation(rng, NOISE_DEG) @ yaw_matrix(rng.uniform(0.0, 2 * np.pi)) @ base
    return _beside(rng, ref, obj, search, rotation, rng.uniform(0.01, 0.07))


def inclined(
    rng: np.random.Generator, ref: ModelInfo, obj: ModelInfo, search: ContactSearch
) -> PlacedPose | None:
    """Foot on the table, top leaning on the reference, the centre of mass between the two."""
    flat = infer_kind(obj) == FLAT
    for _ in range(ATTEMPTS):
        azimuth = rng.uniform(0.0, 2 * np.pi)
        outward = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
        side = np.array([-outward[1], outward[0], 0.0])
        angle = rng.uniform(55.0, 78.0) if flat else rng.uniform(13.0, 50.0)
        rotation = (
            small_rotation(rng, NOISE_DEG)
            @ tilt_matrix(np.radians(angle), azimuth + np.pi)
            @ yaw_matrix(rng.uniform(0.0, 2 * np.pi))
        )
        reach = ref.radius + obj.height + obj.radius + 0.03
        start = outward * reach + side * rng.uniform(-0.4, 0.4) * ref.radius
        start[2] = rng.uniform(0.0005, 0.003) - search.lowest(rotation)
        slid = search.move_to_contact(
            rotation, start, -outward, reach + ref.radius, rng.uniform(0.0003, 0.002)
        )
        if slid is None or not slid[1]:
            continue
        translation = slid[0]
        _, contact = search.nearest_points(rotation, translation)
        posed = obj.vertices @ rotation.T + translation
        foot = posed[np.argmin(posed[:, 2])]
        mass = rotation @ obj.centroid + translation
        lever = (contact - foot)[:2]
        if contact[2] < foot[2] + 0.02 or np.dot(lever, lever) < 1e-6:
            continue  # touching with its foot, not leaning
        share = float(np.dot((mass - foot)[:2], lever) / np.dot(lever, lever))
        if 0.0 <= share <= 1.0:
            return rotation, translation
    return None


# --------------------------------------------------------------------------- which pairs


def _standing_kinds(kind: str) -> bool:
    return kind != UTENSIL


def _elongated(info: ModelInfo, ratio: float) -> bool:
    return info.height >= ratio * float(max(_extents(info.footprint)))


def _lies(kind: str, info: ModelInfo) -> bool:
    """Objects whose lying on their side reads as lying: long ones, and cups."""
    if kind in (CYLINDER, BOTTLE, UTENSIL, BOX):
        return _elongated(info, 1.3)
    return kind == CONTAINER and info.radius < 0.06


def _fits_top(ref: ModelInfo, obj: ModelInfo, base: np.ndarray) -> bool:
    return ref.flat_top and _fits(ref.top_polygon, _footprint(obj, base), 0.004)


def _pair_on_top(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    if ref.cavity is not None:  # on the rim, over the opening: lids, plates, boards, boxes
        if obj_kind not in (FLAT, BOX):
            return False
        size, opening = _extents(_footprint(obj, np.eye(3))), _extents(ref.cavity.opening)
        return bool(np.all(size >= opening + 0.008) and size[1] <= 2.5 * opening[1])
    return _standing_kinds(obj_kind) and _fits_top(ref, obj, np.eye(3))


def _pair_rim(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    if not (
        ref.flat_top and len(ref.corners) >= 4 and obj_kind in (BOX, FLAT, CONTAINER, CYLINDER)
    ):
        return False
    size = _extents(_footprint(obj, np.eye(3)))
    return bool(size[0] >= 0.04 and np.all(size <= _extents(ref.top_polygon)))


def _pair_lying_on_top(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    return _lies(obj_kind, obj) and (_fits_top(ref, obj, LIE_X) or _fits_top(ref, obj, LIE_Y))


def _pair_upside_down(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    # Only objects with a flat rim or lid stand upside down: containers and cans.
    stands = obj_kind == CONTAINER or (
        obj_kind == CYLINDER and obj.flat_top and obj.top_inradius > 0.8 * obj.radius
    )
    return stands and _fits_top(ref, obj, UPSIDE_DOWN)


def _fits_inside(cavity: Cavity, obj: ModelInfo, base: np.ndarray) -> bool:
    centroid_height = (base @ obj.centroid)[2] - (obj.vertices @ base[2]).min()
    return _fits(cavity.low, _footprint(obj, base), 0.003) and (
        centroid_height + cavity.floor < cavity.rim - 0.01
    )


def _pair_inside(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    cavity = ref.cavity
    if cavity is None:
        return False
    if _standing_kinds(obj_kind) and _fits_inside(cavity, obj, np.eye(3)):
        return True
    return _lies(obj_kind, obj) and _fits_inside(cavity, obj, LIE_X)


def _pair_inside_inclined(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    cavity = ref.cavity
    if cavity is None or obj_kind not in (UTENSIL, BOTTLE, CYLINDER, BOX):
        return False
    width = 2 * cavity.inner_radius
    size = _extents(_footprint(obj, np.eye(3)))
    return bool(
        obj.height >= 0.9 * width
        and size[1] <= 0.6 * width
        and obj.height <= 3.0 * cavity.depth + width
    )


def _pair_next_to(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    return _standing_kinds(obj_kind)


def _pair_lying_next_to(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    return _lies(obj_kind, obj)


def _pair_inclined(ref: ModelInfo, obj: ModelInfo, ref_kind: str, obj_kind: str) -> bool:
    if obj_kind not in (UTENSIL, BOTTLE, BOX, FLAT, CYLINDER) or ref.height < 0.04:
        return False
    if min(_extents(ref.footprint)) < 0.4 * max(_extents(obj.footprint)):
        return False  # too slim to lean on
    if obj_kind == FLAT:
        return ref.height >= 0.6 * max(_extents(obj.footprint))
    return obj.height >= 0.08 and _elongated(obj, 1.0) and ref.height >= 0.55 * obj.height


@dataclass(frozen=True)
class RelationGenerator:
    """How to make one relation: which pairs take part and how to place the object."""

    name: str
    place: Callable[[np.random.Generator, ModelInfo, ModelInfo, ContactSearch], PlacedPose | None]
    pair_ok: Callable[[ModelInfo, ModelInfo, str, str], bool]

    def accepts(self, ref: ModelInfo, obj: ModelInfo) -> bool:
        """Whether this relation makes sense for the pair (cheap size and kind rules)."""
        ref_kind = infer_kind(ref)
        if ref.model is obj.model or ref_kind == UTENSIL:
            return False  # a spoon or pen does not stand upright on its own as a reference
        return bool(self.pair_ok(ref, obj, ref_kind, infer_kind(obj)))

    def __call__(
        self,
        rng: np.random.Generator,
        ref: ModelInfo,
        obj: ModelInfo,
        search: ContactSearch | None = None,
    ) -> PlacedPose | None:
        """A verified pose of ``obj`` realising the relation, or ``None``."""
        search = search or ContactSearch(ref.model, obj.model)
        pose = self.place(rng, ref, obj, search)
        if pose is None or not _verify(self.name, ref, obj, *pose, search):
            return None
        if self.name in FULLY_SUPPORTED:
            return pose  # its position on the face is uniformly random already
        return _jittered(rng, self.name, ref, obj, *pose, search)


GENERATORS: dict[str, RelationGenerator] = {
    g.name: g
    for g in (
        RelationGenerator("on_top", on_top, _pair_on_top),
        RelationGenerator("on_top_corner", on_top_corner, _pair_rim),
        RelationGenerator("inside", inside, _pair_inside),
        RelationGenerator("inside_inclined", inside_inclined, _pair_inside_inclined),
        RelationGenerator("next_to", next_to, _pair_next_to),
        RelationGenerator("inclined", inclined, _pair_inclined),
        RelationGenerator("lying_on_top", lying_on_top, _pair_lying_on_top),
        RelationGenerator("upside_down_on_top", upside_down_on_top, _pair_upside_down),
        RelationGenerator("next_to_far", next_to_far, _pair_next_to),
        RelationGenerator("over_the_edge", over_the_edge, _pair_rim),
        RelationGenerator("lying_next_to", lying_next_to, _pair_lying_next_to),
    )
}
