"""Convex polygons in the table plane: hulls, containment, clipping, areas, corners.

Polygons are (n, 2) arrays of vertices in counter-clockwise order.
"""

from __future__ import annotations

import numpy as np


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2-D points (degenerate input gives a tiny square)."""
    from scipy.spatial import ConvexHull, QhullError  # here: scipy.spatial costs 0.5 s to load

    points = np.asarray(points, dtype=float)[:, :2]
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        # collinear or coincident points: a sliver around their bounding box
        centre = (points.min(axis=0) + points.max(axis=0)) / 2
        half = np.ptp(points, axis=0) / 2 + 1e-4
        return centre + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    return points[hull.vertices]  # scipy orders 2-D hull vertices counter-clockwise


def area(polygon: np.ndarray) -> float:
    """Area of a simple polygon (shoelace formula)."""
    if len(polygon) < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def centroid(polygon: np.ndarray) -> np.ndarray:
    """Area centroid of a convex polygon."""
    x, y = polygon[:, 0], polygon[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    total = cross.sum()
    if abs(total) < 1e-15:
        return polygon.mean(axis=0)
    return np.array(
        [((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]
    ) / (3 * total)


def signed_distances(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance of each point inside a convex polygon to its boundary (negative outside).

    Returns, per point, the smallest distance to the polygon's edge lines: positive means
    inside by that much.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))[:, :2]
    start = polygon
    edge = np.roll(polygon, -1, axis=0) - polygon
    length = np.linalg.norm(edge, axis=1)
    keep = length > 1e-12
    start, edge, length = start[keep], edge[keep], length[keep]
    inward = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / length[:, None]  # left normal (CCW)
    offsets = points[:, None, :] - start[None, :, :]
    return np.min(np.einsum("pej,ej->pe", offsets, inward), axis=1)


def contains(polygon: np.ndarray, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether each point lies inside the convex polygon by at least ``margin``."""
    return signed_distances(polygon, points) >= margin


def clip(subject: np.ndarray, clipper: np.ndarray) -> np.ndarray:
    """Intersection of two convex polygons (Sutherland–Hodgman); may be empty (0, 2)."""
    output = [tuple(p) for p in subject]
    count = len(clipper)
    for i in range(count):
        a, b = clipper[i], clipper[(i + 1) % count]
        edge = b - a
        if not output:
            break
        source, output = output, []

        def inside(p: tuple[float, float], a=a, edge=edge) -> bool:
            return edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0]) >= 0.0

        def crossing(p, q, a=a, edge=edge):
            p, q = np.asarray(p), np.asarray(q)
            d = q - p
            denom = edge[0] * d[1] - edge[1] * d[0]
            if abs(denom) < 1e-15:
                return tuple(p)
            s = (edge[0] * (a[1] - p[1]) - edge[1] * (a[0] - p[0])) / -denom
            return tuple(p + s * d)

        for j, current in enumerate(source):
            previous = source[j - 1]
            if inside(current):
                if not inside(previous):
                    output.append(crossing(previous, current))
                output.append(current)
            elif inside(previous):
                output.append(crossing(previous, current))
    return np.asarray(output, dtype=float).reshape(-1, 2)


def outside_fraction(subject: np.ndarray, support: np.ndarray) -> float:
    """Fraction of ``subject``'s area that lies outside ``support`` (both convex)."""
    total = area(subject)
    if total <= 0.0:
        return 0.0
    return float(np.clip(1.0 - area(clip(subject, support)) / total, 0.0, 1.0))


def sharp_corners(
    polygon: np.ndarray, max_angle_deg: float = 120.0, min_edge: float = 0.01
) -> np.ndarray:
    """Vertices whose interior angle is at most ``max_angle_deg`` (the corners of a box top).

    Nearly collinear vertices and vertices of tiny edges (a round top's facets) are not
    corners: a disc has none.
    """
    corners = []
    count = len(polygon)
    for i in range(count):
        prev, here, nxt = polygon[i - 1], polygon[i], polygon[(i + 1) % count]
        a, b = prev - here, nxt - here
        la, lb = np.linalg.norm(a), np.linalg.norm(b)
        if la < min_edge or lb < min_edge:
            continue
        angle = np.degrees(np.arccos(np.clip(np.dot(a, b) / (la * lb), -1.0, 1.0)))
        if angle <= max_angle_deg:
            corners.append(here)
    return np.asarray(corners, dtype=float).reshape(-1, 2)


def simplify(polygon: np.ndarray, tolerance: float = 1e-4) -> np.ndarray:
    """Drop vertices that lie (within ``tolerance``) on the line through their neighbours."""
    keep = []
    count = len(polygon)
    for i in range(count):
        prev, here, nxt = polygon[i - 1], polygon[i], polygon[(i + 1) % count]
        edge = nxt - prev
        length = np.linalg.norm(edge)
        if length < 1e-12:
            continue
        off = abs(edge[0] * (here[1] - prev[1]) - edge[1] * (here[0] - prev[0])) / length
        if off > tolerance:
            keep.append(here)
    return np.asarray(keep, dtype=float).reshape(-1, 2) if len(keep) >= 3 else polygon
