"""Where scenes, captions, the table and the camera go in the 3-D view.

Scenes are laid out in a grid of equal cells on one table, the first row at the back so
that rows read top to bottom and columns left to right from the camera, which looks along
+y, raised above the table.  Each scene is only translated (its footprint centred in its
cell), which leaves the relation it shows unchanged.  meshcat 0.3.2 always aims the camera
at the world origin, so the whole view is lowered until the middle of the content is there.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from teachbot.geometry import Pose
from teachbot.scene import Scene

CELL_SPREAD = 1.5  # cell width / widest scene: room between neighbouring scenes
CELL_PAD = 0.04  # m
MIN_CELL = 0.16  # m
CAPTION_HEIGHT = 0.11  # of the cell width, at most
CAPTION_GAP = 0.03  # m between the tallest object and the captions
TABLE_MARGIN = 0.06  # m
TABLE_THICKNESS = 0.01  # m
CAMERA_FOV = 30.0  # degrees, vertical
ASSUMED_ASPECT = 1.6  # browser window width / height the view is framed for
FRAME_MARGIN = 1.12
KEEP_RATIO = 0.6  # a previous layout is kept for scenes down to this fraction of its size


@dataclass(frozen=True)
class Cell:
    """One scene's place: ``offset`` moves the scene, the caption sits above its cell."""

    offset: np.ndarray
    caption_position: np.ndarray
    caption_max_width: float
    caption_height: float


@dataclass(frozen=True)
class Layout:
    cells: list[Cell]
    lift: float  # the content is lowered by this so that its middle is the origin
    table_center: np.ndarray
    table_size: np.ndarray
    camera_position: np.ndarray  # world frame, relative to the (lowered) content
    caption_tilt: float  # rad about x: captions face the camera
    grid: tuple[int, int]  # columns, rows
    # cell width, cell depth, height of the tallest scene, half the depth of the deepest
    frame: tuple[float, float, float, float]

    @property
    def root_matrix(self) -> np.ndarray:
        matrix = np.eye(4)
        matrix[2, 3] = -self.lift
        return matrix


def posed_bounds(scene: Scene, extra_object_poses: Iterable[Pose] = ()) -> np.ndarray:
    """World bounding box ``[[min x, y, z], [max x, y, z]]`` of a scene's two posed meshes
    (and of its object at further poses, e.g. candidate placements)."""
    reference = scene.reference.pose.apply(scene.reference_model().mesh.vertices)
    object_vertices = scene.object_model().mesh.vertices
    clouds = [reference, scene.object.pose.apply(object_vertices)]
    clouds += [pose.apply(object_vertices) for pose in extra_object_poses]
    points = np.concatenate(clouds)
    return np.stack([points.min(axis=0), points.max(axis=0)])


def _keep(needed: tuple[float, ...], previous: tuple[float, ...]) -> bool:
    return all(KEEP_RATIO * old <= new <= old for new, old in zip(needed, previous, strict=True))


def grid_layout(
    bounds: Sequence[np.ndarray], columns: int | None = None, previous: Layout | None = None
) -> Layout:
    """Lay out scenes with the given bounding boxes in a grid (one row by default).

    Parameters
    ----------
    bounds : sequence of (2, 3) arrays
        Each scene's world bounding box (`posed_bounds`).
    columns : int, optional
        Scenes per row; all in one row when omitted.
    previous : Layout, optional
        The layout shown before.  Its cell size and height are kept when the new scenes fit
        and are not much smaller, so that stepping through similar queries does not make
        the view jump (nor re-aim the camera).
    """
    count = len(bounds)
    if count == 0:
        raise ValueError("nothing to lay out")
    columns = count if columns is None else max(1, min(columns, count))
    rows = math.ceil(count / columns)
    sizes = np.array([b[1] - b[0] for b in bounds])
    elevation = math.radians(28.0 if rows == 1 else 50.0)
    cell_width = max(sizes[:, 0].max() * CELL_SPREAD + CELL_PAD, MIN_CELL)
    # Captions keep one size in the picture (which frames all columns), within their cell.
    caption_height = min(CAPTION_HEIGHT / 2 * columns, CAPTION_HEIGHT) * cell_width
    top = max(max(float(b[1][2]) for b in bounds), 0.0)
    cell_depth = max(sizes[:, 1].max() * 1.3 + CELL_PAD, MIN_CELL, 0.6 * cell_width)
    if rows > 1:
        # Seen from above at the camera's elevation, a row's captions hide the ground up to
        # this far behind them: the row behind must start further back.
        caption_shadow = (top + CAPTION_GAP + caption_height) / math.tan(elevation)
        cell_depth = max(cell_depth, sizes[:, 1].max() + caption_shadow + CELL_PAD)
    # Captions stand at the back edge of the deepest scene: behind every object, all in line.
    caption_back = float(sizes[:, 1].max()) / 2
    frame = (cell_width, cell_depth, top, caption_back)
    if previous is not None and previous.grid == (columns, rows) and _keep(frame, previous.frame):
        cell_width, cell_depth, top, caption_back = frame = previous.frame
        caption_height = min(CAPTION_HEIGHT / 2 * columns, CAPTION_HEIGHT) * cell_width
    caption_z = top + CAPTION_GAP + caption_height / 2

    cells = []
    for index, box in enumerate(bounds):
        row, column = divmod(index, columns)
        center = np.array(
            [(column - (columns - 1) / 2) * cell_width, ((rows - 1) / 2 - row) * cell_depth, 0.0]
        )
        footprint_center = (box[0] + box[1]) / 2
        offset = center - np.array([footprint_center[0], footprint_center[1], 0.0])
        cells.append(
            Cell(
                offset=offset,
                caption_position=np.array([center[0], center[1] + caption_back, caption_z]),
                caption_max_width=0.92 * cell_width,
                caption_height=caption_height,
            )
        )

    width, depth = columns * cell_width, rows * cell_depth
    height = caption_z + caption_height / 2
    # Half the content's apparent size across and up the picture, then the distance
    # at which it fills the field of view.
    half_up = (depth * math.sin(elevation) + height * math.cos(elevation)) / 2
    tan_v = math.tan(math.radians(CAMERA_FOV) / 2)
    distance = FRAME_MARGIN * max(width / 2 / (tan_v * ASSUMED_ASPECT), half_up / tan_v)
    distance += depth / 2 * math.cos(elevation)
    camera = distance * np.array([0.0, -math.cos(elevation), math.sin(elevation)])
    return Layout(
        cells=cells,
        lift=height / 2,
        table_center=np.array([0.0, 0.0, -TABLE_THICKNESS / 2]),
        table_size=np.array([width + TABLE_MARGIN, depth + TABLE_MARGIN, TABLE_THICKNESS]),
        camera_position=camera,
        caption_tilt=math.pi / 2 - elevation,
        grid=(columns, rows),
        frame=frame,
    )
