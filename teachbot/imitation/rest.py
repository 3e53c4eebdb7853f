"""Rest poses: where the object comes to rest on its support, and leaning on the reference.

The grid of the paper puts the object at fixed heights; past it, the search also tries
each rotation at every x, y resting on what is under it.  What is under it is a height map
of the reference (upright at the origin, on the table z = 0) seen from above: where a ray
straight down first meets the reference in each cell, so that over a box it reads its top face,
over a cup's opening its bottom, over its wall its rim, and 0 (the table) beside it.  The
object at (x, y) rests where its samples first meet that map when lowered: centred on a
top face, standing on a container's bottom, on the table beside the reference.

Leaning (`lean_pose`): a tilted object whose foot rests is slid, foot on its support,
towards where its top leans until it touches the reference (python-fcl), then settled:
a bottle leaning on a box, a spoon in a mug leaning on its rim.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from teachbot.geometry import ObjectModel, Pose, in_collision, tilt_degrees
from teachbot.imitation.grid import Grid, grid_for

# Height map cell (m): a can of 6.6 cm fits a cup opening of 7.2 cm.
CELL = 0.0025
# A height-map cell at most this high (m) is the table (the reference is not under it).
TABLE_HEIGHT = 1e-4
# The rest pass's x, y spacing at most (m; upright rotations at half of it).
REST_STEP = 0.02
# Object samples looked at per rotation (the map sees the object's underside among them).
REST_SAMPLES = 600
# Above the first contact by this (m): the settling of the feasibility walk closes it.
REST_CLEARANCE = 0.002
# Rest rotations: yaws of upright (tilt ≈ 0) rotations over a half turn, and azimuths of
# tilted ones over a full turn (where they lean matters), each at this many spins of the
# object about its own axis.
REST_YAWS = 4
REST_AZIMUTHS = 8
REST_SPINS = 1
UPRIGHT_BELOW = 3.0  # degrees: a tilt below this is upright (its azimuth means nothing)
# Leaning: slid at most this far (m) in steps of this, then the contact found by bisection.
LEAN_REACH = 0.30
LEAN_STEP = 0.005
LEAN_BISECTIONS = 7
LEAN_GAP = 0.001  # backed off from the contact by this (m)
LEAN_MIN_TILT = 10.0  # degrees; objects tilted less stand and are not slid
LEAN_SEEDS = 40  # tilted rest poses (best by loss) slid to a lean
LEAN_PER_ROTATION = 3  # rest poses of one rotation slid at most
# The best poses found at rest are tried again at rest nearby (their rotations): offsets
# of a quarter of the grid step, ± two of them in x and y, where a grid step decides
# between one corner of a box covered and two, or a shaker on the edge and over it.
NEARBY_SEEDS = 3
NEARBY_OFFSETS = 5


@dataclass(frozen=True)
class HeightMap:
    """The reference's top surface seen from above, on a square grid of cells.

    ``heights[i, j]`` is the height of the cell whose lower corner is ``origin + (i, j) ·
    cell``; off the map the table (0).
    """

    origin: np.ndarray  # (2,)
    cell: float
    heights: np.ndarray  # (I, J)

    def at(self, xy: np.ndarray) -> np.ndarray:
        """Heights at ``xy`` (..., 2): the map's cell, 0 off the map."""
        index = np.floor((xy - self.origin) / self.cell).astype(np.int64)
        i, j = index[..., 0], index[..., 1]
        inside = (i >= 0) & (j >= 0) & (i < self.heights.shape[0]) & (j < self.heights.shape[1])
        out = np.zeros(i.shape)
        out[inside] = self.heights[i[inside], j[inside]]
        return out


_MAPS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def height_map(reference_model: ObjectModel, cell: float = CELL) -> HeightMap:
    """The height map of a reference standing upright at the origin (cached per model).

    Each cell holds the height where a ray straight down through its centre first meets
    the reference's mesh (0 where it meets none: the table).
    """
    cached = _MAPS.get(reference_model)
    if cached is not None and cached.cell == cell:
        return cached
    bounds = reference_model.bounds
    origin = bounds[0, :2] - cell
    shape = tuple(int(n) for n in np.ceil((bounds[1, :2] - origin) / cell) + 1)
    i, j = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    centres = origin + (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * cell
    start = bounds[1, 2] + 0.01
    origins = np.column_stack([centres, np.full(len(centres), start)])
    down = np.tile([0.0, 0.0, -1.0], (len(origins), 1))
    hits, rays, _ = reference_model.mesh.ray.intersects_location(origins, down, multiple_hits=True)
    heights = np.zeros(len(origins))
    if len(rays):
        np.maximum.at(heights, rays, hits[:, 2])  # the first hit going down is the highest
    result = HeightMap(origin=origin, cell=cell, heights=heights.reshape(shape))
    _MAPS[reference_model] = result
    return result


def rest_grid(grid: Grid, reference_model: ObjectModel, object_model: ObjectModel) -> Grid:
    """The x, y the rest pass tries (tilted rotations; upright ones at half its step): at
    ``grid``'s step but at most `REST_STEP` (a search over x, y alone stays cheap at the
    default grid's spacing when the grid is coarser), its bounds grown (as `grid_for`
    grows the default grid's) to reach the reference's sides by the object's size, so that
    a wide lid finds room beside a wide board even on a grid given smaller."""
    grown = grid_for(reference_model, object_model, base=grid)
    return Grid(
        x=(min(grid.x[0], grown.x[0]), max(grid.x[1], grown.x[1])),
        y=(min(grid.y[0], grown.y[0]), max(grid.y[1], grown.y[1])),
        z=grid.z,
        step=min(grid.step, REST_STEP),
    )


def rest_rotations(tilts: list[float]) -> np.ndarray:
    """(R, 3, 3) rotations at each tilt (degrees): upright ones at `REST_YAWS` yaws, tilted
    ones leaning towards `REST_AZIMUTHS` directions, each at `REST_SPINS` spins."""
    rotations = []
    for tilt in tilts:
        spins = np.arange(REST_SPINS) * 90.0 / REST_SPINS
        if tilt < UPRIGHT_BELOW:
            turns = np.arange(REST_YAWS) * 180.0 / REST_YAWS
            for turn in turns:
                rotations.append(Rotation.from_euler("zx", [turn, tilt], degrees=True))
            continue
        for azimuth in np.arange(REST_AZIMUTHS) * 360.0 / REST_AZIMUTHS:
            for spin in spins:
                rotations.append(Rotation.from_euler("zxz", [spin, tilt, azimuth], degrees=True))
    return np.stack([r.as_matrix() for r in rotations])


def rest_rotation_counts(tilts) -> tuple[int, int]:
    """How many upright and how many tilted rotations `rest_rotations` makes for ``tilts``."""
    upright = sum(1 for t in tilts if t < UPRIGHT_BELOW)
    return upright * REST_YAWS, (len(tilts) - upright) * REST_AZIMUTHS * REST_SPINS


def rest_heights(
    heights: HeightMap,
    object_model: ObjectModel,
    rotations: np.ndarray,
    xy: np.ndarray,
    cancelled: Callable[[], bool] | None = None,
) -> np.ndarray | None:
    """(R, T) translation heights at which each rotation rests at each ``xy`` (T, 2).

    The object lowered at (x, y) stops at the first of its samples to meet the height map
    (or its lowest point on the table): z = max over samples of map(x, y + sample) − sample z.
    ``cancelled()`` is asked before each rotation; once it says so, None is returned.
    """
    samples = np.asarray(object_model.points, dtype=float)
    if len(samples) > REST_SAMPLES:
        samples = samples[np.linspace(0, len(samples) - 1, REST_SAMPLES).astype(int)]
    vertices = np.asarray(object_model.mesh.vertices, dtype=float)
    out = np.empty((len(rotations), len(xy)))
    for r, rotation in enumerate(rotations):
        if cancelled is not None and cancelled():
            return None
        posed = samples @ rotation.T
        under = heights.at(xy[:, None, :] + posed[None, :, :2])  # (T, S)
        on_reference = np.max(under - posed[None, :, 2], axis=1)
        on_table = -float((vertices @ rotation[2]).min())
        out[r] = np.maximum(on_reference, on_table)
    return out + REST_CLEARANCE


def lean_direction(rotation: np.ndarray) -> np.ndarray | None:
    """The horizontal direction the object's top leans to (its up axis seen from above)."""
    up = rotation[:2, 2]
    norm = float(np.linalg.norm(up))
    return None if norm < 1e-6 else np.array([up[0] / norm, up[1] / norm, 0.0])


def lean_pose(
    reference_model: ObjectModel, object_model: ObjectModel, rotation: np.ndarray, start: np.ndarray
) -> np.ndarray | None:
    """Slide the object from ``start`` (a free rest translation) towards where its top
    leans until it touches the reference; the translation `LEAN_GAP` short of the contact,
    or None when it does not touch within `LEAN_REACH` or does not start free."""
    direction = lean_direction(rotation)
    if direction is None:
        return None

    def collides(translation: np.ndarray) -> bool:
        pose = Pose.from_rotation_matrix(rotation, translation)
        return in_collision(reference_model, Pose(), object_model, pose)

    here = np.asarray(start, dtype=float)
    if collides(here):
        return None
    travelled = 0.0
    while travelled < LEAN_REACH:
        nxt = here + direction * LEAN_STEP
        if collides(nxt):
            free, blocked = here, nxt
            for _ in range(LEAN_BISECTIONS):
                middle = (free + blocked) / 2
                if collides(middle):
                    blocked = middle
                else:
                    free = middle
            backed = free - direction * LEAN_GAP
            return backed if not collides(backed) else free
        here, travelled = nxt, travelled + LEAN_STEP
    return None


def nearby_rest_poses(
    heights: HeightMap, object_model: ObjectModel, seeds: list[Pose], step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rest poses around ``seeds`` (their rotations, x, y a quarter of ``step`` apart).

    Returns
    -------
    rotations : (S, 3, 3) the seeds' rotations
    translations : (S, NEARBY_OFFSETS², 3) each seed's poses, resting on ``heights``
    """
    line = step / 4 * (np.arange(NEARBY_OFFSETS) - NEARBY_OFFSETS // 2)
    offsets = np.stack(np.meshgrid(line, line, indexing="ij"), -1).reshape(-1, 2)
    rotations = np.stack([pose.rotation_matrix for pose in seeds])
    xy = np.stack([pose.translation[:2] + offsets for pose in seeds])  # (S, O, 2)
    z = np.stack(
        [
            rest_heights(heights, object_model, rotations[k : k + 1], xy[k])[0]
            for k in range(len(seeds))
        ]
    )
    return rotations, np.concatenate([xy, z[..., None]], axis=-1)


def leaning_seeds(
    loss: np.ndarray,
    rotation_index: np.ndarray,
    rotations: np.ndarray,
    lean: Callable[[int, int], np.ndarray | None],
    cancelled: Callable[[], bool] = lambda: False,
) -> list[tuple[int, np.ndarray]]:
    """The best tilted rest poses by ``loss`` slid to a lean: (pose index, leaning
    translation) for at most `LEAN_SEEDS` of them, `LEAN_PER_ROTATION` per rotation.

    ``lean(i, r)``: pose ``i`` (of rotation ``r``) slid until it leans, ``None`` if it
    cannot; ``rotation_index[i]`` is the rotation of pose ``i``.
    """
    tilted = tilt_degrees(rotations) >= LEAN_MIN_TILT
    per_rotation = np.zeros(len(rotations), dtype=int)
    chosen: list[tuple[int, np.ndarray]] = []
    for i in np.argsort(loss, kind="stable"):
        r = int(rotation_index[i])
        if len(chosen) >= LEAN_SEEDS or not np.isfinite(loss[i]) or cancelled():
            break
        if not tilted[r] or per_rotation[r] >= LEAN_PER_ROTATION:
            continue
        per_rotation[r] += 1
        moved = lean(int(i), r)
        if moved is not None:
            chosen.append((int(i), moved))
    return chosen
