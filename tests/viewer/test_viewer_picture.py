"""Pictures without a display (`teachbot.viewer.picture`), scenes in words, `view --png`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from teachbot.errors import InputError
from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene, load_scene
from teachbot.viewer.picture import PictureCache, render_scene
from teachbot.viewer.wording import describe_in_words, tilt_words
from tests.viewer.conftest import blue_mask, red_mask
from tests.viewer.test_viewer_cli import run

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_a_picture_shows_the_reference_blue_and_the_object_red():
    picture = render_scene(load_scene(EXAMPLES / "cylinder_on_box.json"), 160, 120)
    assert picture.size == (160, 120) and picture.mode == "RGB"
    pixels = np.asarray(picture).astype(int)
    assert red_mask(pixels).sum() > 200
    assert blue_mask(pixels).sum() > 200


def test_the_object_above_is_drawn_above_the_reference():
    pixels = np.asarray(
        render_scene(load_scene(EXAMPLES / "cylinder_on_box.json"), 200, 200)
    ).astype(int)
    red_rows = np.nonzero(red_mask(pixels))[0]
    blue_rows = np.nonzero(blue_mask(pixels))[0]
    assert red_rows.mean() < blue_rows.mean()  # image rows grow downwards


@pytest.mark.parametrize("size", [(0, 100), (100, 5000), (10, 10)])
def test_picture_sizes_are_bounded(size):
    with pytest.raises(InputError):
        render_scene(load_scene(EXAMPLES / "cylinder_on_box.json"), *size)


def test_the_cache_draws_each_scene_once_per_size():
    cache = PictureCache()
    scene = load_scene(EXAMPLES / "cylinder_on_box.json")
    first = cache.picture(scene, 64, 48)
    renamed = Scene("another name", scene.reference, scene.object)
    assert cache.picture(renamed, 64, 48) is first  # same content, same picture
    assert cache.renders == 1
    moved = Scene(
        "moved", scene.reference, Placement(scene.object.model, Pose(np.array([0.3, 0, 0])))
    )
    cache.picture(moved, 64, 48)
    cache.picture(scene, 96, 48)
    assert cache.renders == 3


@pytest.mark.parametrize(
    ("degrees", "words"),
    [
        (0, "standing"),
        (8, "standing"),
        (30, "leaning 30°"),
        (90, "lying"),
        (100, "lying"),
        (130, "tipped over 130°"),
        (180, "upside down"),
    ],
)
def test_tilt_in_words(degrees, words):
    assert tilt_words(degrees) == words


@pytest.mark.parametrize(
    ("example", "tilt", "contact"),
    [
        ("cylinder_on_box", "standing", "resting on the box"),
        ("cylinder_lying_on_plate", "lying", "resting on the plate"),
        ("cup_in_bowl", "standing", "inside the bowl"),
        ("cup_beside_box", "standing", "7 cm from the box"),
    ],
)
def test_examples_in_words(example, tilt, contact):
    scene = load_scene(EXAMPLES / f"{example}.json")
    reference = scene.reference.model.removeprefix("builtin:")
    words = describe_in_words(scene, reference)
    assert (words.tilt, words.contact) == (tilt, contact)


def test_upside_down_in_words():
    scene = load_scene(EXAMPLES / "cylinder_on_box.json")
    raised = scene.object.pose.translation + np.array([0, 0, 0.2])
    flipped = Pose(raised, np.array([0.0, 1.0, 0.0, 0.0]))
    words = describe_in_words(
        Scene("flipped", scene.reference, Placement(scene.object.model, flipped)), "box"
    )
    assert words.tilt == "upside down"
    assert words.contact.endswith("cm from the box")


def test_view_png_writes_a_picture_without_a_browser(tmp_path, capsys, monkeypatch):
    import teachbot.cli.view

    def no_viewer(*args, **kwargs):
        raise AssertionError("--png must not open the 3-D view")

    monkeypatch.setattr(teachbot.cli.view, "open_viewer", no_viewer)
    out = tmp_path / "out.png"
    code, _, err = run(
        capsys,
        "view",
        str(EXAMPLES / "cylinder_on_box.json"),
        str(EXAMPLES / "cup_beside_box.json"),
        "--png",
        str(out),
    )
    assert code == 0, err
    assert f"wrote {out}" in err
    pixels = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert pixels.shape[1] > pixels.shape[0]  # two scenes side by side
    left, right = np.array_split(pixels, 2, axis=1)
    for half in (left, right):
        assert red_mask(half).sum() > 200 and blue_mask(half).sum() > 200


def test_view_png_with_html_is_bad_input(tmp_path, capsys):
    code, _, err = run(
        capsys,
        "view",
        str(EXAMPLES / "cylinder_on_box.json"),
        "--png",
        str(tmp_path / "a.png"),
        "--html",
        str(tmp_path / "a.html"),
    )
    assert code == 2 and err.strip().startswith("error:") and "--png" in err
    assert not (tmp_path / "a.png").exists()
