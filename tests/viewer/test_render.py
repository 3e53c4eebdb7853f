"""The view as a browser draws it: headless Chromium screenshots of the live page and the
static snapshot."""

from __future__ import annotations

import numpy as np

from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene
from tests.viewer.conftest import blue_mask, dark_mask, red_mask

MIN_PIXELS = 300  # of each colour in each half: a drawn object, not a stray pixel


def assert_both_scenes_drawn(image: np.ndarray) -> None:
    half = image.shape[1] // 2
    for side, part in (("left", image[:, :half]), ("right", image[:, half:])):
        blue, red, text = blue_mask(part).sum(), red_mask(part).sum(), dark_mask(part).sum()
        assert blue > MIN_PIXELS, f"no blue reference object in the {side} half ({blue} px)"
        assert red > MIN_PIXELS, f"no red moving object in the {side} half ({red} px)"
        assert text > 100, f"no caption text in the {side} half ({text} px)"


def test_live_page_shows_demo_and_neighbour_side_by_side(
    shared_viewer, screenshot, demo_scene, neighbour_scene
):
    shared_viewer.show_pair(demo_scene, neighbour_scene, "demo 2 / 3", "neighbour 5 of 8")
    image = screenshot(shared_viewer.url, name="pair_live.png")
    assert_both_scenes_drawn(image)


def test_static_snapshot_shows_the_pair(
    shared_viewer, screenshot, demo_scene, neighbour_scene, tmp_path
):
    shared_viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
    page = tmp_path / "pair.html"
    page.write_text(shared_viewer.static_html(), encoding="utf-8")
    image = screenshot(page.as_uri(), name="pair_static.png")
    assert_both_scenes_drawn(image)


def test_switching_to_the_next_query_replaces_the_neighbour(
    shared_viewer, screenshot, demo_scene, neighbour_scene
):
    # The next neighbour: the same models, the cup moved far to one side of the bowl.
    moved = Scene(
        "cup_far_left", Placement("builtin:bowl"), Placement("builtin:open_cup", Pose([-0.3, 0, 0]))
    )
    shared_viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
    before = screenshot(shared_viewer.url, name="switch_before.png")
    shared_viewer.show_pair(demo_scene, moved, "demo 1 / 1", "neighbour 2 of 8")
    after = screenshot(shared_viewer.url, name="switch_after.png")
    assert_both_scenes_drawn(after)
    half = after.shape[1] // 2

    def columns(mask: np.ndarray) -> np.ndarray:
        return np.nonzero(mask[:, half:])[1]

    # The cup was right of the bowl and is now left of it, drawn once (not also at the
    # old place: every red pixel of the right half lies left of the bowl).
    assert columns(red_mask(before)).mean() > columns(blue_mask(before)).mean()
    assert columns(red_mask(after)).max() < columns(blue_mask(after)).min()


def test_imitation_result_with_faint_candidates(
    shared_viewer, screenshot, demo_scene, neighbour_scene
):
    # A pair first, so that the result also shows that the second slot is cleared.
    shared_viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
    result = Scene(
        "result", Placement("builtin:bowl"), Placement("builtin:open_cup", Pose([0.0, 0.0, 0.004]))
    )
    candidates = [Pose([0.13, 0.0, 0.0]), Pose([-0.13, 0.0, 0.0]), Pose([0.0, 0.0, 0.004])]
    shared_viewer.show_result(result, candidates, caption="result: loss 0.12")
    image = screenshot(shared_viewer.url, name="result_live.png")
    width = image.shape[1]
    middle = image[:, width // 4 : 3 * width // 4]
    assert blue_mask(middle).sum() > MIN_PIXELS
    assert red_mask(middle).sum() > MIN_PIXELS
    assert dark_mask(middle).sum() > 100
    r, g, b = (image[..., i] for i in range(3))
    # Transparent red over the light table and background: pink, not the solid red.
    faint = (r - g > 20) & (r - b > 15) & ~red_mask(image) & (r > 150)
    assert faint.sum() > MIN_PIXELS, f"no faint candidate poses drawn ({faint.sum()} px)"
