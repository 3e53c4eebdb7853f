"""The object's outline seen from above, against the reference's: how much of a container's
opening it covers, how much of it hangs beyond the reference.

A lid 2 cm off the centre of a bowl still rests on the rim, stands and touches the bowl as
a demo's lid touched its pot, and the descriptor at a 2–3 cm leaf finds it *closer* to
demos of small objects standing off-centre on boxes than the centred lid; a can standing
on a book 5 mm from where it would hang over the edge is within 0.1 % of loss of one that
hangs over.  Nothing the search compares says that a lid covers or that a can sticks out;
the demos do (`teachbot.imitation.contact.DemoContacts`).

Both are read from the reference's height map (`teachbot.imitation.rest`), for an object
resting over the reference's top: the opening is the cells well below the top that its
higher cells enclose (a bowl's inside; a box, a board or a carton's gable has none), the
overhang the share of the object's outline over cells of the table.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from teachbot.geometry import ObjectModel, Pose
from teachbot.imitation.rest import TABLE_HEIGHT, height_map

# Cells this far (m) below the reference's top are lower than its rim.
OPENING_DEPTH = 0.005
# Covering, an object rests on the rim all the way round: it spans the opening grown by
# this much (m) of rim.
RIM = 0.005
# The share of the opening's cells an object must have under it to cover the opening.
COVERING = 1.0
# An object whose lowest point is at most this far (m) below the top rests over the
# reference, not in it or beside it.
OVER_TOLERANCE = 0.01
# The spacing (m) of the points of an outline whose share over the table is its overhang.
OVERHANG_STEP = 0.005

_OPENINGS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_HULLS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Opening:
    """A reference's opening seen from above (the reference upright at the origin): the x,
    y (m) of every other height-map cell (in x and in y) of it and its inner `RIM` of rim,
    and the corners of the convex hull of all its cells (a convex outline holding the
    corners holds every cell)."""

    cells: np.ndarray  # (n, 2)
    corners: np.ndarray  # (m, 2)

    @property
    def empty(self) -> bool:
        return len(self.cells) == 0


def reference_opening(reference_model: ObjectModel) -> Opening:
    """The reference's `Opening` (empty when it has none; cached per model)."""
    cached = _OPENINGS.get(reference_model)
    if cached is not None:
        return cached
    heights = height_map(reference_model)
    top = float(reference_model.bounds[1, 2])
    high = heights.heights >= top - OPENING_DEPTH
    enclosed = ndimage.binary_fill_holes(high) & ~high
    if enclosed.any():
        steps = round(RIM / heights.cell)
        enclosed = ndimage.binary_dilation(enclosed, iterations=steps)
    cells = heights.origin + (np.argwhere(enclosed) + 0.5) * heights.cell
    corners = cells
    if len(cells) >= 3:
        try:
            corners = cells[ConvexHull(cells).vertices]
        except QhullError:  # all in a line: every cell is a corner
            pass
    sparse = np.argwhere(enclosed[::2, ::2]) * 2
    opening = Opening(heights.origin + (sparse + 0.5) * heights.cell, corners)
    _OPENINGS[reference_model] = opening
    return opening


def outline_shares(
    reference_model: ObjectModel, object_model: ObjectModel, pose: Pose
) -> tuple[float, float]:
    """(covered, overhang) of the object at ``pose``, the reference upright at the origin.

    ``covered``: the share of the reference's opening under the object's outline when the
    object rests over the opening; NaN when the reference has no opening or the object is
    not over it (in it, beside it, or clear of it).  ``overhang``: the share of the
    object's outline beyond the reference (over the table) when it rests over the
    reference's top; NaN when it does not.  The outline is the object's convex hull
    projected on the table.
    """
    outline = _outline_over(reference_model, object_model, pose)
    if outline is None:
        return float("nan"), float("nan")
    return _covered(reference_opening(reference_model), outline), _overhang(
        reference_model, outline
    )


def _covered(opening: Opening, outline: _Outline) -> float:
    if opening.empty:
        return float("nan")
    low, high = opening.cells.min(axis=0), opening.cells.max(axis=0)
    if np.any(outline.max < low) or np.any(outline.min > high):
        return float("nan")
    if outline.contains(opening.corners).all():
        return 1.0
    inside = outline.contains(opening.cells)
    if not inside.any():
        return float("nan")  # beside the opening: on the rim, or clear of it
    return min(float(inside.mean()), np.nextafter(1.0, 0.0))  # a corner is out


def _overhang(reference_model: ObjectModel, outline: _Outline) -> float:
    heights = height_map(reference_model)
    step = OVERHANG_STEP
    axes = [
        np.arange(lo + step / 2, hi, step) for lo, hi in zip(outline.min, outline.max, strict=True)
    ]
    if min(len(axis) for axis in axes) == 0:
        return float("nan")  # thinner than a sample's spacing seen from above
    samples = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
    under = samples[outline.contains(samples)]
    if len(under) == 0:
        return float("nan")
    return float(np.mean(heights.at(under) <= TABLE_HEIGHT))


class _Outline:
    """A convex outline on the table: its bounds and a point-in-outline test."""

    def __init__(self, xy: np.ndarray) -> None:
        self.min, self.max = xy.min(axis=0), xy.max(axis=0)
        try:
            self._equations = ConvexHull(xy).equations
        except QhullError:  # a degenerate outline (a rod seen end-on) holds nothing
            self._equations = None

    def contains(self, xy: np.ndarray) -> np.ndarray:
        if self._equations is None:
            return np.zeros(len(xy), dtype=bool)
        eq = self._equations
        return np.all(xy @ eq[:, :2].T + eq[:, 2] <= 1e-9, axis=1)


def _outline_over(
    reference_model: ObjectModel, object_model: ObjectModel, pose: Pose
) -> _Outline | None:
    """The object's outline when it rests over the reference's top, else None."""
    points = pose.apply(_hull_vertices(object_model))
    if points[:, 2].min() < float(reference_model.bounds[1, 2]) - OVER_TOLERANCE:
        return None
    return _Outline(points[:, :2])


def _hull_vertices(object_model: ObjectModel) -> np.ndarray:
    """The vertices of the object's convex hull (cached per model): its outline from above
    and its lowest point, at any pose, for a few hundred points instead of thousands."""
    cached = _HULLS.get(object_model)
    if cached is None:
        cached = np.asarray(object_model.mesh.convex_hull.vertices, dtype=float)
        _HULLS[object_model] = cached
    return cached
