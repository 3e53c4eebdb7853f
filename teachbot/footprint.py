"""h_c, where the object lies over the reference's footprint: the descriptor's fifth block.

The reference's footprint is its cloud seen from above, boxed by its smallest bounding
rectangle in xy (found over the directions of its convex hull's edges).  Each object point
is inside the rectangle's extent along both of its axes, beyond it along one (beside a side)
or beyond it along both (beside a corner); h_c is the share of the object's points in each.
A round reference (a can, a pot, a bowl: its hull fills less than `ROUND_FILL` of the
rectangle) has no corners, and its rectangle's axes are arbitrary, so "beyond both" counts as
"beyond one" there.  Not in the paper: it tells an object hanging over an edge from one on a
corner, which h_θ, h_φ and h_d blur.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: A footprint whose convex hull fills less of its bounding rectangle is round (a disc fills
#: π/4 ≈ 0.79, a box 1).
ROUND_FILL = 0.9
SHARES = 3  # inside, beyond one side, beyond a corner


@dataclass(frozen=True)
class FootprintFrame:
    """The reference's bounding rectangle in xy: ``axes`` rows are its unit directions,
    ``low`` / ``high`` the extent of the reference's points along them; ``has_corners``
    False for a round reference."""

    axes: np.ndarray  # (2, 2)
    low: np.ndarray  # (2,)
    high: np.ndarray  # (2,)
    has_corners: bool

    def __post_init__(self) -> None:
        for array in (self.axes, self.low, self.high):
            array.setflags(write=False)  # frames are cached and shared

    @property
    def area(self) -> float:
        return float(np.prod(self.high - self.low))


def footprint_frame(reference_points: np.ndarray) -> FootprintFrame:
    """The smallest bounding rectangle of the reference's points in xy (one of its sides
    lies along an edge of their convex hull).

    Cached by the points' values: a search describes its poses chunk by chunk against the
    same reference, and the hull costs about as much as describing a few dozen poses.
    """
    xy = np.ascontiguousarray(np.asarray(reference_points, dtype=np.float64)[:, :2])
    return _frame_of(xy.tobytes(), len(xy))


@lru_cache(maxsize=64)
def _frame_of(data: bytes, count: int) -> FootprintFrame:
    from scipy.spatial import ConvexHull, QhullError

    xy = np.frombuffer(data, dtype=np.float64).reshape(count, 2)
    try:
        hull = ConvexHull(xy)
    except QhullError:  # the points lie on a line seen from above: no area, no corners
        return _bounds(xy, np.array([1.0, 0.0]), has_corners=False)
    corners = xy[hull.vertices]
    edges = np.roll(corners, -1, axis=0) - corners
    edges = edges[np.linalg.norm(edges, axis=1) > 0]
    best = min((_bounds(xy, edge, has_corners=True) for edge in edges), key=lambda f: f.area)
    # ConvexHull's volume is the area in two dimensions
    round_ = best.area <= 0 or hull.volume / best.area < ROUND_FILL
    return FootprintFrame(best.axes, best.low, best.high, has_corners=not round_)


def _bounds(xy: np.ndarray, direction: np.ndarray, has_corners: bool) -> FootprintFrame:
    u = direction / np.linalg.norm(direction)
    axes = np.array([u, [-u[1], u[0]]])
    along = xy @ axes.T
    return FootprintFrame(axes, along.min(axis=0), along.max(axis=0), has_corners)


def footprint_histograms(
    frame: FootprintFrame,
    object_points: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
) -> np.ndarray:
    """(P, 3) h_c of the object's points moved as ``R_i p + t_i``: the shares inside the
    footprint's extent, beyond it along one axis, beyond it along both."""
    # the xy of R p + t along the rectangle's axes: (A R[:2]) p + A t[:2]
    mapped = np.einsum("ab,pbc->pac", frame.axes, rotations[:, :2, :])  # (P, 2, 3)
    along = mapped @ np.asarray(object_points, dtype=np.float64).T  # (P, 2, M)
    along += (translations[:, :2] @ frame.axes.T)[:, :, None]
    low, high = frame.low[None, :, None], frame.high[None, :, None]
    beyond = (along < low).view(np.int8) + (along > high).view(np.int8)  # never both
    beyond = beyond.sum(axis=1, dtype=np.int8)  # (P, M): 0, 1 or 2 axes
    if not frame.has_corners:
        beyond = np.minimum(beyond, 1)
    counts = np.stack([(beyond == k).sum(axis=1) for k in range(SHARES)], axis=1)
    return counts / float(len(object_points))
