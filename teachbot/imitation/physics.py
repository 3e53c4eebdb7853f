"""Feasibility of a pose: free of the table and the reference, resting, not tipping over.

The reference stands at the origin with identity rotation on the table z = 0.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from teachbot.geometry import ObjectModel, Pose, in_collision

# How far below the table plane (m) the object's lowest vertex may reach: rounding only.
TABLE_TOLERANCE = 1e-4
# Settling a pose onto its support (require_support): the gap left above a contact (m),
# the step of the downward march and the bisections that find the contact.
SETTLE_CLEARANCE = 0.001
_SETTLE_STEP = 0.005
_SETTLE_BISECTIONS = 10
# Mesh vertices (`foot_rests`) or surface samples (`is_stable`) this close (m) to the table
# touch it; vertices this close to the reference touch it too.
CONTACT_TOLERANCE = 0.003
# Object surface samples this close (m) to the reference's samples touch it (`is_stable`).
LEAN_TOLERANCE = 0.006
# A centre of mass this close (m) outside its support's hull still counts as over it.
HULL_TOLERANCE = 1e-9
# Object surface samples (a random subset) the foot and the stability tests look at.
_STABILITY_SAMPLES = 4000


def lowest_offsets(model: ObjectModel, rotations: np.ndarray) -> np.ndarray:
    """Per rotation, the lowest z of the rotated mesh (before translation)."""
    vertices = np.asarray(model.mesh.vertices, dtype=float)
    return np.min(np.einsum("rj,vj->rv", rotations[:, 2, :], vertices), axis=1)


def _contains_any(
    container: ObjectModel, pose_container: Pose, other: ObjectModel, pose_other: Pose
) -> bool:
    """True when a vertex of ``other`` lies inside the closed mesh of ``container``.

    Mesh–mesh collision tests only surfaces: a small object entirely inside a closed box
    is not a collision for fcl.  One vertex suffices when the surfaces do not intersect.
    """
    mesh = container.mesh
    if not mesh.is_watertight:
        return False
    point = pose_other.apply(np.asarray(other.mesh.vertices[:1], dtype=float))
    local = pose_container.inverse().apply(point)
    return bool(mesh.contains(local)[0])


def _lowest(model: ObjectModel, pose: Pose) -> float:
    return float(pose.apply(model.mesh.vertices)[:, 2].min())


def is_free(reference_model: ObjectModel, object_model: ObjectModel, pose: Pose) -> bool:
    """Not below the table, not intersecting the reference, neither inside the other."""
    origin = Pose()
    if _lowest(object_model, pose) < -TABLE_TOLERANCE:
        return False
    if in_collision(reference_model, origin, object_model, pose):
        return False
    return not (
        _contains_any(reference_model, origin, object_model, pose)
        or _contains_any(object_model, pose, reference_model, origin)
    )


def settle_pose(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    max_drop: float,
    clearance: float = SETTLE_CLEARANCE,
    cancelled: Callable[[], bool] | None = None,
) -> Pose | None:
    """Lower the object straight down until it rests on the reference or on the table.

    The object keeps its rotation and x, y.  It stops ``clearance`` (m) above the first
    contact with the reference (surface contact counts as collision), or with its lowest
    point on the table z = 0.  It rests only when its lowest point is what touches
    (`foot_rests`): a tilted object caught by its side on the reference's edge, its foot
    in the air, would slide on down.

    ``cancelled()`` is asked before each collision check of the drop (a search's cancel):
    once it says so, the drop stops and None is returned.

    Returns
    -------
    Pose or None
        The resting pose, or None when the pose is not free to begin with, the object
        would have to fall farther than ``max_drop`` (m) (it floats), or it would not stay
        where the drop stops it (its foot does not rest), or when cancelled.
    """
    stop = cancelled or _never
    if not is_free(reference_model, object_model, pose):
        return None
    rotation = pose.rotation_matrix
    x, y, z = pose.translation
    to_table = max(0.0, _lowest(object_model, pose))
    limit = min(max_drop, to_table)

    def dropped(amount: float) -> Pose:
        return Pose.from_rotation_matrix(rotation, [x, y, z - amount])

    def collides(amount: float) -> bool:
        return in_collision(reference_model, Pose(), object_model, dropped(amount))

    step = max(min(_SETTLE_STEP, limit / 2), 1e-6)
    free = 0.0
    while free < limit:
        if stop():
            return None
        nxt = min(free + step, limit)
        if collides(nxt):
            blocked = nxt
            for _ in range(_SETTLE_BISECTIONS):
                if stop():
                    return None
                middle = 0.5 * (free + blocked)
                if collides(middle):
                    blocked = middle
                else:
                    free = middle
            resting = dropped(max(free - clearance, 0.0))
            if stop():
                return None
            return resting if foot_rests(reference_model, object_model, resting) else None
        free = nxt
    if to_table <= max_drop:
        return dropped(to_table)
    return None


def _never() -> bool:
    return False


def foot_rests(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    tolerance: float = CONTACT_TOLERANCE,
) -> bool:
    """Whether the object's lowest part touches the table or the reference.

    The lowest part: the mesh vertices within ``tolerance`` (m) of the lowest one, and the
    object's surface samples as low (a face wider than what it rests on touches it between
    its vertices: a box lying on a lid's knob, a lid wider than a bowl's rim).  An object
    held up only by a contact higher up (a box caught by its side on a drawer's edge, its
    foot in the air) does not rest: it would slide until its foot meets something, and
    the pose it would end in is not this one.
    """
    vertices = pose.apply(object_model.mesh.vertices)
    lowest = float(vertices[:, 2].min())
    if lowest <= tolerance:
        return True
    import trimesh

    foot = vertices[vertices[:, 2] <= lowest + tolerance]
    _, gap, _ = trimesh.proximity.closest_point(reference_model.mesh, foot)
    reach = tolerance + SETTLE_CLEARANCE
    if np.min(gap) <= reach:
        return True
    samples = pose.apply(object_model.points[:_STABILITY_SAMPLES])
    foot = samples[samples[:, 2] <= lowest + tolerance]
    if not len(foot):
        return False
    # The reference's samples lie about a millimetre apart: within half a spacing of
    # its surface, a sample that touches it is no farther than ``reach`` from one.
    gap, _ = reference_model.surface_tree.query(foot, k=1, distance_upper_bound=reach)
    return bool(np.any(np.isfinite(gap)))


_CENTRES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _centre_of_mass(model: ObjectModel) -> np.ndarray:
    """Centre of mass of a solid mesh (its surface centroid when it is not watertight)."""
    centre = _CENTRES.get(model)
    if centre is None:
        mesh = model.mesh
        centre = np.asarray(mesh.center_mass if mesh.is_watertight else mesh.centroid, dtype=float)
        _CENTRES[model] = centre
    return centre


def support_points(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    tolerance: float = CONTACT_TOLERANCE,
) -> np.ndarray:
    """(S, 3) points where the posed object touches the table or the reference.

    On the table: the object's surface samples within ``tolerance`` (m) of z = 0.  On the
    reference: for each object sample within `LEAN_TOLERANCE` of the reference's surface
    samples (a settled pose rests a millimetre above its first contact, a leaning one may
    stand a few off its second, and samples lie a few apart), the nearest reference sample,
    so that the support ends at the reference's edges however far the object overhangs
    them.  Surface samples, not mesh vertices: a bottle's side on a rim has no vertex there.
    """
    points = pose.apply(object_model.points[:_STABILITY_SAMPLES])
    contacts = [points[points[:, 2] <= tolerance]]
    bounds = reference_model.bounds
    near = np.all(
        (points >= bounds[0] - LEAN_TOLERANCE) & (points <= bounds[1] + LEAN_TOLERANCE), axis=1
    )
    if near.any():
        gap, index = reference_model.surface_tree.query(
            points[near], k=1, distance_upper_bound=LEAN_TOLERANCE
        )
        contacts.append(reference_model.points[np.unique(index[np.isfinite(gap)])])
    return np.concatenate(contacts)


def is_stable(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    tolerance: float = CONTACT_TOLERANCE,
) -> bool:
    """Whether the resting object stays put: its centre of mass is over its support.

    The support is `support_points` (table contacts and contacts with the reference, on
    whatever side: an object leaning on the reference is held up by it); the object is
    stable when the vertical line through its centre of mass crosses their convex hull
    (seen from above).  A lid tilted onto one edge in the open, a shaker hanging over a
    box's edge past its centre, or a pose that touches nothing, is not.
    """
    points = support_points(reference_model, object_model, pose, tolerance)[:, :2]
    if len(points) < 3:
        return False
    centre = pose.apply(_centre_of_mass(object_model)[None])[0, :2]
    # The hull's edges, not a triangulation of the points: a Delaunay triangulation of a
    # few dozen contacts along a thin strip (a drawer lying on its side) took qhull ~0.5 s
    # of CPU, the hull ~0.3 ms, with the same answers.
    try:
        hull = ConvexHull(points)
    except QhullError:  # all support points on a line
        return False
    inside = hull.equations[:, :2] @ centre + hull.equations[:, 2] <= HULL_TOLERANCE
    return bool(np.all(inside))


def is_feasible(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    *,
    require_support: bool = False,
    support_tolerance: float = 0.02,
    require_stable: bool = False,
) -> bool:
    """Whether the object at ``pose`` may stand there next to the reference at the origin.

    Infeasible: the object's lowest point below the table (z < 0), its mesh intersecting
    the reference's (python-fcl; touching counts as collision), one object inside the
    other's closed volume, and with ``require_support`` a floating object (one that would
    fall farther than ``support_tolerance`` (m) before resting on the reference or the
    table), and with ``require_stable`` too one that would tip over once resting
    (`is_stable`).
    """
    if require_support:
        settled = settle_pose(reference_model, object_model, pose, support_tolerance)
        if settled is None:
            return False
        return not require_stable or is_stable(reference_model, object_model, settled)
    return is_free(reference_model, object_model, pose)
