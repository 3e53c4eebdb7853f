"""What a posed object touches: the reference, the table, both, or nothing.

The descriptor sees how far the object's points are from the reference's, not whether the
object is held by the reference or by the table: a plate resting off-centre on a bowl's
rim, its far edge on the table, can look much like a plate on the bowl.  The demos say
what held their objects; with ``match_contact`` the search keeps the poses held the same
way (`search_pose`'s ``demo_contacts``, each demo's `scene_contact`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from teachbot.errors import InputError
from teachbot.geometry import ObjectModel, Pose, distance
from teachbot.imitation.rest import height_map

# A mesh this close (m) to the other, or a lowest point this close to the table, touches.
# Settled poses rest a millimetre above their contact; demos carry a few of noise.
CONTACT_GAP = 0.006
# A height-map cell at most this high (m) is the table (the reference is not under it).
TABLE_HEIGHT = 1e-4

# The contacts kept are those of at least this share of the demos (`check_contacts`).
CONTACT_SHARE = 0.25

CONTACTS: tuple[str, ...] = ("reference", "table", "both", "none")


def contact_of(
    reference_model: ObjectModel,
    reference_pose: Pose,
    object_model: ObjectModel,
    object_pose: Pose,
    gap: float = CONTACT_GAP,
) -> str:
    """What the posed object touches (world frame, the table is z = 0): one of `CONTACTS`.

    It touches the reference when the meshes come within ``gap`` (m); the table when some
    of its mesh vertices within ``gap`` of z = 0 are not also within ``gap`` of the
    reference (a can standing on a cup's bottom a few millimetres above the table rests
    on the cup, not on the table).
    """
    vertices = object_pose.apply(np.asarray(object_model.mesh.vertices, dtype=float))
    low = vertices[vertices[:, 2] <= gap]
    on_table = False
    if len(low):
        local = reference_pose.inverse().apply(low)
        _, away, _ = trimesh.proximity.closest_point(reference_model.mesh, local)
        on_table = bool(np.any(away > gap))
    on_reference = distance(reference_model, reference_pose, object_model, object_pose) <= gap
    if on_table and on_reference:
        return "both"
    if on_reference:
        return "reference"
    return "table" if on_table else "none"


def scene_contact(scene) -> str:
    """What a scene's object touches (`contact_of` of its two posed models)."""
    return contact_of(
        scene.reference_model(), scene.reference.pose, scene.object_model(), scene.object.pose
    )


def check_contacts(demo_contacts: Sequence[str]) -> frozenset[str]:
    """The contacts the search keeps: those of at least `CONTACT_SHARE` of the demos (a
    demo or two set down a few millimetres from the reference do not open the search to
    every pose that touches it).

    Raises
    ------
    InputError
        An unknown contact, or none at all.
    """
    contacts = [str(c) for c in demo_contacts]
    if not contacts:
        raise InputError("demo contacts: at least one is needed")
    unknown = sorted(set(contacts) - set(CONTACTS))
    if unknown:
        raise InputError(f"unknown demo contacts {unknown} (known: {', '.join(CONTACTS)})")
    least = CONTACT_SHARE * len(contacts)
    return frozenset(c for c in set(contacts) if contacts.count(c) >= least)


def pose_contact(
    reference_model: ObjectModel, object_model: ObjectModel, pose: Pose, gap: float = CONTACT_GAP
) -> str:
    """What the object at ``pose`` touches, the reference upright at the origin (as
    `contact_of`, the table told from the reference by the reference's height map: quick
    enough for every pose of a search's walk)."""
    vertices = pose.apply(np.asarray(object_model.mesh.vertices, dtype=float))
    low = vertices[vertices[:, 2] <= gap]
    on_table = bool(len(low)) and bool(
        np.any(height_map(reference_model).at(low[:, :2]) <= TABLE_HEIGHT)
    )
    on_reference = distance(reference_model, Pose(), object_model, pose) <= gap
    if on_table and on_reference:
        return "both"
    if on_reference:
        return "reference"
    return "table" if on_table else "none"


def contacts_match(found: str, demo_contacts: frozenset[str]) -> bool:
    """Whether a pose held as ``found`` is held as some demo's object was."""
    return found in demo_contacts
