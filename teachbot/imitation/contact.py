"""What a posed object touches (the reference, the table, both, nothing), how far apart,
how high it rests.

The descriptor sees how far the object's points are from the reference's, not whether the
object is held by the reference or by the table: a plate resting off-centre on a bowl's
rim, its far edge on the table, can look much like a plate on the bowl; a lid 15 cm from
a board much like one 5 cm from it, a box lying on a lid's low brim much like one lying
on its top.  The demos say what held their objects, how far from the reference and how
high they rested; with ``match_contact`` the search keeps the poses held the same way, as
far and as high (`search_pose`'s ``demo_contacts``, each demo's `scene_contact`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teachbot.errors import InputError
from teachbot.geometry import ObjectModel, Pose, distance, tilt_degrees
from teachbot.imitation.outline import COVERING, outline_shares
from teachbot.imitation.rest import TABLE_HEIGHT, height_map

# A mesh this close (m) to the other, or a lowest point this close to the table, touches.
# Settled poses rest a millimetre above their contact; demos carry a few of noise.
CONTACT_GAP = 0.006
# The contacts kept are those of at least this share of the demos (`DemoContacts`).
CONTACT_SHARE = 0.25
# A pose's gap to the reference may lie this far (m) outside the demos' range of gaps.
GAP_TOLERANCE = 0.01
# A pose's resting height (its lowest point over the reference's top) may lie this far
# outside the demos' range of them.
HEIGHT_TOLERANCE = 0.2
# A pose's overhang (the share of its outline beyond the reference) may lie this share
# of the demos' least below it and of their most above it: shares scale with the object,
# and a can hanging over a book's edge by 0.18 where the demos' hung by 0.23–0.37 stands on
# the book for a judge (and a teacher).
OVERHANG_TOLERANCE = 0.1
# A reference tilted less than this (degrees) stands: its opening is where its model has it.
UPRIGHT_REFERENCE = 20.0

CONTACTS: tuple[str, ...] = ("reference", "table", "both", "none")


@dataclass(frozen=True)
class Contact:
    """What a posed object touches (one of `CONTACTS`), its gap to the reference (m) and
    the height of its lowest point as a fraction of the reference's top (0 on the table,
    about 1 on top of the reference, a little above 0 on a container's bottom), and the
    share of the reference's opening it covers when it rests over one and the share of its
    outline beyond the reference when it rests over the reference's top (each NaN
    otherwise: `teachbot.imitation.outline`)."""

    touches: str
    gap: float
    height: float = 0.0
    covered: float = float("nan")
    overhang: float = float("nan")


@dataclass(frozen=True)
class DemoContacts:
    """What the demos' objects touched (those of at least `CONTACT_SHARE` of the demos: a
    demo or two set down a few millimetres from the reference do not open the search to
    every pose that touches it), the range of their gaps to the reference and of their
    resting heights; ``covering`` when every demo whose object rested over an opening
    covered it (and one did); the range of the overhangs of those that rested over the
    reference's top and not over an opening (any, when none did)."""

    touches: frozenset[str]
    gaps: tuple[float, float]
    heights: tuple[float, float] = (-np.inf, np.inf)
    covering: bool = False
    overhangs: tuple[float, float] = (-np.inf, np.inf)

    @classmethod
    def of(cls, demo_contacts: Sequence[Contact]) -> DemoContacts:
        """The demos' contacts summed up; `InputError` for none or an unknown one."""
        contacts = list(demo_contacts)
        if not contacts:
            raise InputError("demo contacts: at least one is needed")
        for contact in contacts:
            if not isinstance(contact, Contact) or contact.touches not in CONTACTS:
                raise InputError(f"not a demo contact: {contact!r} (touches one of {CONTACTS})")
        kinds = [c.touches for c in contacts]
        least = CONTACT_SHARE * len(kinds)
        gaps = [max(0.0, float(c.gap)) for c in contacts]
        heights = [float(c.height) for c in contacts]
        shares = [float(c.covered) for c in contacts if np.isfinite(c.covered)]
        # Over an opening the overhang says how large the lid is, not where it stands.
        overhangs = [
            float(c.overhang) for c in contacts if np.isfinite(c.overhang) and np.isnan(c.covered)
        ]
        return cls(
            touches=frozenset(k for k in set(kinds) if kinds.count(k) >= least),
            gaps=(min(gaps), max(gaps)),
            heights=(min(heights), max(heights)),
            covering=bool(shares) and min(shares) >= COVERING,
            overhangs=(min(overhangs), max(overhangs)) if overhangs else (-np.inf, np.inf),
        )

    def matches(self, contact: Contact) -> bool:
        """Whether a pose touching as ``contact`` is held and placed as the demos were."""
        lo, hi = self.gaps
        gap = max(0.0, contact.gap)
        low, high = self.heights
        uncovered = self.covering and bool(contact.covered < COVERING)  # False for NaN
        least, most = self.overhangs
        hangs_otherwise = (
            np.isfinite(contact.overhang)
            and np.isnan(contact.covered)
            and not (
                least * (1 - OVERHANG_TOLERANCE)
                <= contact.overhang
                <= most * (1 + OVERHANG_TOLERANCE)
            )
        )
        return (
            contact.touches in self.touches
            and lo - GAP_TOLERANCE <= gap <= hi + GAP_TOLERANCE
            and low - HEIGHT_TOLERANCE <= contact.height <= high + HEIGHT_TOLERANCE
            and not uncovered
            and not hangs_otherwise
        )


def _kind(on_table: bool, on_reference: bool) -> str:
    if on_table and on_reference:
        return "both"
    if on_reference:
        return "reference"
    return "table" if on_table else "none"


def contact_of(
    reference_model: ObjectModel,
    reference_pose: Pose,
    object_model: ObjectModel,
    object_pose: Pose,
    gap: float = CONTACT_GAP,
) -> Contact:
    """What the posed object touches (world frame, the table is z = 0), and how far.

    It touches the reference when the meshes come within ``gap`` (m); the table when some
    of its mesh vertices within ``gap`` of z = 0 are not also within ``gap`` of the
    reference (a can standing on a cup's bottom a few millimetres above the table rests
    on the cup, not on the table).
    """
    vertices = object_pose.apply(np.asarray(object_model.mesh.vertices, dtype=float))
    low = vertices[vertices[:, 2] <= gap]
    on_table = False
    if len(low):
        import trimesh  # on first use, as `teachbot.geometry` does

        local = reference_pose.inverse().apply(low)
        _, away, _ = trimesh.proximity.closest_point(reference_model.mesh, local)
        on_table = bool(np.any(away > gap))
    apart = distance(reference_model, reference_pose, object_model, object_pose)
    top = float(reference_pose.apply(reference_model.mesh.vertices)[:, 2].max())
    height = float(vertices[:, 2].min()) / max(top, 1e-6)
    covered = overhang = float("nan")
    if tilt_degrees(reference_pose.rotation_matrix) <= UPRIGHT_REFERENCE:
        relative = reference_pose.inverse().compose(object_pose)
        covered, overhang = outline_shares(reference_model, object_model, relative)
    return Contact(_kind(on_table, apart <= gap), float(apart), height, covered, overhang)


def scene_contact(scene) -> Contact:
    """What a scene's object touches (`contact_of` of its two posed models)."""
    return contact_of(
        scene.reference_model(), scene.reference.pose, scene.object_model(), scene.object.pose
    )


def pose_contact(
    reference_model: ObjectModel, object_model: ObjectModel, pose: Pose, gap: float = CONTACT_GAP
) -> Contact:
    """What the object at ``pose`` touches, the reference upright at the origin (as
    `contact_of`, the table told from the reference by the reference's height map: quick
    enough for every pose of a search's walk)."""
    vertices = pose.apply(np.asarray(object_model.mesh.vertices, dtype=float))
    low = vertices[vertices[:, 2] <= gap]
    on_table = bool(len(low)) and bool(
        np.any(height_map(reference_model).at(low[:, :2]) <= TABLE_HEIGHT)
    )
    apart = distance(reference_model, Pose(), object_model, pose)
    height = float(vertices[:, 2].min()) / max(float(reference_model.bounds[1, 2]), 1e-6)
    covered, overhang = outline_shares(reference_model, object_model, pose)
    return Contact(_kind(on_table, apart <= gap), float(apart), height, covered, overhang)
