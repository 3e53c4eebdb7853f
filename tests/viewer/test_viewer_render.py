"""The view as a browser draws it: a headless Chromium page kept open on the live view (as a
teacher's browser is), and one-shot screenshots of the static snapshot."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene
from tests.viewer.browser import HeadlessPage
from tests.viewer.conftest import WINDOW, blue_mask, dark_mask, red_mask

MIN_PIXELS = 300  # of each colour in each half: a drawn object, not a stray pixel


@pytest.fixture(scope="module")
def page(chromium, shared_viewer, tmp_path_factory) -> Iterator[HeadlessPage]:
    opened = HeadlessPage(chromium, shared_viewer.url, tmp_path_factory.mktemp("chromium"), WINDOW)
    try:
        opened.wait_for("window.viewer && viewer.connection && viewer.connection.readyState == 1")
        # The server replays the current scene on connecting; wait until that has arrived.
        count, stable_since = opened.messages_received(), time.monotonic()
        while time.monotonic() - stable_since < 0.5:
            time.sleep(0.1)
            now = opened.messages_received()
            if now != count:
                count, stable_since = now, time.monotonic()
        opened.evaluate("window.loadedOnce = true")  # gone if the page ever reloads
        yield opened
    finally:
        opened.close()


def shown(page: HeadlessPage, viewer, name: str, action: Callable[[], None]) -> np.ndarray:
    """Run ``action`` on the viewer, wait until the open page has drawn it, screenshot it."""
    received, sent = page.messages_received(), viewer.commands_sent
    action()
    page.wait_until_drawn(received + viewer.commands_sent - sent)
    assert page.evaluate("window.loadedOnce === true"), "the page was reloaded"
    keep = os.environ.get("TEACHBOT_KEEP_SCREENSHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
    return page.screenshot(Path(keep) / name if keep else None)


def assert_both_scenes_drawn(image: np.ndarray) -> None:
    half = image.shape[1] // 2
    for side, part in (("left", image[:, :half]), ("right", image[:, half:])):
        blue, red, text = blue_mask(part).sum(), red_mask(part).sum(), dark_mask(part).sum()
        assert blue > MIN_PIXELS, f"no blue reference object in the {side} half ({blue} px)"
        assert red > MIN_PIXELS, f"no red moving object in the {side} half ({red} px)"
        assert text > 100, f"no caption text in the {side} half ({text} px)"


def columns(mask: np.ndarray) -> np.ndarray:
    return np.nonzero(mask)[1]


def test_open_page_shows_demo_and_neighbour_side_by_side(
    shared_viewer, page, demo_scene, neighbour_scene
):
    image = shown(
        page,
        shared_viewer,
        "pair_live.png",
        lambda: shared_viewer.show_pair(
            demo_scene, neighbour_scene, "demo 2 / 3", "neighbour 5 of 8"
        ),
    )
    assert_both_scenes_drawn(image)


def test_switching_queries_updates_the_open_page(shared_viewer, page, demo_scene, neighbour_scene):
    before = shown(
        page,
        shared_viewer,
        "switch_before.png",
        lambda: shared_viewer.show_pair(
            demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8"
        ),
    )
    # The next neighbour: the same models, the cup moved to the other side of the bowl.
    moved = Scene(
        "cup_left", Placement("builtin:bowl"), Placement("builtin:open_cup", Pose([-0.15, 0, 0]))
    )
    after = shown(
        page,
        shared_viewer,
        "switch_after.png",
        lambda: shared_viewer.show_pair(demo_scene, moved, "demo 1 / 1", "neighbour 2 of 8"),
    )
    assert_both_scenes_drawn(after)
    half = after.shape[1] // 2
    # The cup was right of the bowl and is now left of it, drawn once (not also at the old
    # place: every red pixel of the right half lies left of the bowl).
    assert columns(red_mask(before[:, half:])).mean() > columns(blue_mask(before[:, half:])).mean()
    assert columns(red_mask(after[:, half:])).max() < columns(blue_mask(after[:, half:])).min()
    # The view kept its framing: the demo did not move.
    assert np.abs(before[:, : half - 50] - after[:, : half - 50]).mean() < 2


def test_captions_come_back_after_being_hidden(shared_viewer, page, demo_scene, neighbour_scene):
    blank = shown(
        page,
        shared_viewer,
        "captions_hidden.png",
        lambda: shared_viewer.show_pair(demo_scene, neighbour_scene, "", ""),
    )
    assert dark_mask(blank).sum() < 50
    again = shown(
        page,
        shared_viewer,
        "captions_again.png",
        lambda: shared_viewer.show_pair(
            demo_scene, neighbour_scene, "demo 3 / 3", "neighbour 8 of 8"
        ),
    )
    assert_both_scenes_drawn(again)


def test_imitation_result_with_faint_candidates(shared_viewer, page, neighbour_scene):
    result = Scene(
        "result", Placement("builtin:bowl"), Placement("builtin:open_cup", Pose([0.0, 0.0, 0.004]))
    )
    candidates = [Pose([0.13, 0.0, 0.0]), Pose([-0.13, 0.0, 0.0]), Pose([0.0, 0.0, 0.004])]
    image = shown(
        page,
        shared_viewer,
        "result_live.png",
        lambda: shared_viewer.show_result(result, candidates, caption="result: loss 0.12"),
    )
    width = image.shape[1]
    middle = image[:, width // 4 : 3 * width // 4]
    assert blue_mask(middle).sum() > MIN_PIXELS
    assert red_mask(middle).sum() > MIN_PIXELS
    assert dark_mask(middle).sum() > 100
    # The pair's second scene is gone: nothing blue or red in the outer quarters.
    outer = np.concatenate([image[:, : width // 8], image[:, -width // 8 :]], axis=1)
    assert blue_mask(outer).sum() + red_mask(outer).sum() < 50
    r, g, b = (image[..., i] for i in range(3))
    # Transparent red over the light table and background: pink, not the solid red.
    faint = (r - g > 20) & (r - b > 15) & ~red_mask(image) & (r > 150)
    assert faint.sum() > MIN_PIXELS, f"no faint candidate poses drawn ({faint.sum()} px)"


def test_static_snapshot_shows_the_pair(
    shared_viewer, screenshot, demo_scene, neighbour_scene, tmp_path
):
    shared_viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
    snapshot = tmp_path / "pair.html"
    snapshot.write_text(shared_viewer.static_html(), encoding="utf-8")
    assert_both_scenes_drawn(screenshot(snapshot.as_uri(), name="pair_static.png"))
