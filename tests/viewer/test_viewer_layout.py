"""Where scenes, captions and the camera go (no server needed)."""

from __future__ import annotations

import numpy as np

from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene
from teachbot.viewer.layout import grid_layout, posed_bounds
from teachbot.viewer.server import parse_zmq_url


def footprint(bounds: np.ndarray, offset: np.ndarray) -> tuple[float, float]:
    return bounds[0][0] + offset[0], bounds[1][0] + offset[0]


def test_side_by_side_scenes_do_not_overlap(demo_scene, neighbour_scene):
    bounds = [posed_bounds(demo_scene), posed_bounds(neighbour_scene)]
    layout = grid_layout(bounds)
    (_left_lo, left_hi), (right_lo, _right_hi) = (
        footprint(b, cell.offset) for b, cell in zip(bounds, layout.cells, strict=True)
    )
    assert left_hi < right_lo  # the demo is left of the neighbour, with room between
    assert right_lo - left_hi > 0.02
    # Scenes are only moved over the table, never lifted or sunk.
    assert all(cell.offset[2] == 0 for cell in layout.cells)


def test_captions_sit_above_everything_and_the_camera_looks_from_the_front(
    demo_scene, neighbour_scene
):
    bounds = [posed_bounds(demo_scene), posed_bounds(neighbour_scene)]
    layout = grid_layout(bounds)
    tallest = max(b[1][2] for b in bounds)
    for cell in layout.cells:
        assert cell.caption_position[2] - cell.caption_height / 2 > tallest
    x, y, z = layout.camera_position
    assert abs(x) < 1e-9 and y < 0 and z > 0  # in front (−y), above the table
    # The table holds both scenes.
    half = layout.table_size[:2] / 2
    for b, cell in zip(bounds, layout.cells, strict=True):
        assert np.all(np.abs(b[:, :2] + cell.offset[:2]) <= half)


def test_bigger_scenes_are_framed_from_further_away(demo_scene):
    small = grid_layout([posed_bounds(demo_scene)])
    wide = Scene("wide", Placement("builtin:box"), Placement("builtin:cylinder", Pose([0.6, 0, 0])))
    large = grid_layout([posed_bounds(wide)])
    assert np.linalg.norm(large.camera_position) > 1.5 * np.linalg.norm(small.camera_position)


def test_similar_queries_keep_the_framing(demo_scene, neighbour_scene):
    first = grid_layout([posed_bounds(demo_scene), posed_bounds(neighbour_scene)])
    nearer = Scene(
        "nearer", Placement("builtin:bowl"), Placement("builtin:open_cup", Pose([0.12, 0, 0]))
    )
    second = grid_layout([posed_bounds(demo_scene), posed_bounds(nearer)], previous=first)
    assert np.array_equal(second.camera_position, first.camera_position)
    far = Scene("far", Placement("builtin:bowl"), Placement("builtin:open_cup", Pose([0.6, 0, 0])))
    third = grid_layout([posed_bounds(demo_scene), posed_bounds(far)], previous=second)
    assert np.linalg.norm(third.camera_position) > np.linalg.norm(second.camera_position)


def test_grid_rows_go_back_from_the_camera(demo_scene):
    layout = grid_layout([posed_bounds(demo_scene)] * 5, columns=3)
    ys = [cell.offset[1] for cell in layout.cells]
    assert ys[0] == ys[1] == ys[2] > ys[3] == ys[4]  # the first row is at the back
    xs = [cell.caption_position[0] for cell in layout.cells]
    assert xs[0] < xs[1] < xs[2] and xs[3] < xs[4]
    # The front row's captions, seen from the camera, end before the back row's scenes start.
    bounds = posed_bounds(demo_scene)
    _, y, z = layout.camera_position
    front, back = layout.cells[3], layout.cells[0]
    caption_top = front.caption_position[2] + front.caption_height / 2
    hidden_up_to = front.caption_position[1] + caption_top * (-y / z)
    assert hidden_up_to < bounds[0][1] + back.offset[1]


def test_zmq_urls():
    assert parse_zmq_url("tcp://127.0.0.1:6000") == ("127.0.0.1", 6000)
    for bad in ("http://127.0.0.1:7000/static/", "tcp://host", "127.0.0.1:6000"):
        try:
            parse_zmq_url(bad)
        except ValueError as exc:
            assert "zmq URL" in str(exc)
        else:
            raise AssertionError(f"accepted {bad!r}")
