"""`teachbot scene new`: place an object with keys, watch the picture, save the scene file."""

from __future__ import annotations

import numpy as np
import pytest
from tui_helpers import run_async, settle

from teachbot.cli import main
from teachbot.errors import InputError
from teachbot.geometry import in_collision, load_model, min_height
from teachbot.scene import load_scene
from teachbot.scene_draft import SceneDraft
from teachbot.tui.pictures import ScenePicture
from teachbot.tui.scene_editor import SceneEditorApp
from teachbot.tui.widgets import SceneCard
from teachbot.viewer import NullViewer


def test_a_draft_starts_beside_the_reference_on_the_table():
    draft = SceneDraft("builtin:tui_small_box", "builtin:tui_can")
    assert min_height(draft.object_model, draft.pose) == pytest.approx(0, abs=1e-9)
    assert not in_collision(
        draft.reference_model, draft.scene().reference.pose, draft.object_model, draft.pose
    )


def test_drop_rests_the_object_on_the_reference():
    draft = SceneDraft("builtin:tui_small_box", "builtin:tui_can")
    draft.pose = draft.pose.__class__(np.array([0.0, 0.0, 0.3]), draft.pose.rotation)
    draft.drop()
    top = load_model("builtin:tui_small_box").bounds[1, 2]
    assert min_height(draft.object_model, draft.pose) == pytest.approx(top, abs=1e-3)
    assert not in_collision(
        draft.reference_model, draft.scene().reference.pose, draft.object_model, draft.pose
    )


def test_tipping_over_goes_standing_lying_upside_down():
    draft = SceneDraft("builtin:tui_small_box", "builtin:tui_can")
    tilts = []
    for _ in range(3):
        tilts.append(round(draft.scene().object_tilt()))
        draft.tip()
    assert tilts == [0, 90, 180]
    assert min_height(draft.object_model, draft.pose) >= -1e-9  # never below the table


def test_moves_are_bounded_and_a_cut_in_object_is_not_dropped():
    draft = SceneDraft("builtin:tui_small_box", "builtin:tui_can")
    for _ in range(500):
        draft.change_step(1)
        draft.move(dx=1)
    assert np.linalg.norm(draft.pose.translation[:2]) <= 2.0
    draft.pose = draft.pose.__class__(np.array([0.0, 0.0, 0.0]), draft.pose.rotation)
    with pytest.raises(InputError, match="cuts into the reference"):
        draft.drop()


@run_async
async def test_keys_move_the_object_and_s_saves_the_scene(tmp_path):
    out = tmp_path / "can_on_box.json"
    draft = SceneDraft("builtin:tui_small_box", "builtin:tui_can", relation="on top", name="can")
    app = SceneEditorApp(draft, out, NullViewer("off"))
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        card = app.query_one("#editor-card", SceneCard)
        assert card.query_one(ScenePicture).shown is not None  # the picture is drawn
        assert "standing" in card.words and "from the tui_small_box" in card.words
        start = draft.pose.translation.copy()
        await pilot.press("left", "left")
        await settle(pilot)
        assert draft.pose.translation[0] == pytest.approx(start[0] - 2 * draft.step)
        # Over the box, raise, drop: it rests on the box.
        draft.pose = draft.pose.__class__(np.array([0.0, 0.0, 0.25]), draft.pose.rotation)
        await pilot.press("plus", "d")
        await settle(pilot)
        assert "resting on the tui_small_box" in card.words
        await pilot.press("o")
        await settle(pilot)
        assert "lying" in card.words
        await pilot.press("s")
        await settle(pilot)
        assert app.saved
        await pilot.press("q")
    scene = load_scene(out)
    assert scene.relation == "on top" and scene.object.model == "builtin:tui_can"
    assert scene.object_tilt() == pytest.approx(90, abs=1e-6)


@run_async
async def test_quitting_unsaved_asks_once(tmp_path):
    app = SceneEditorApp(
        SceneDraft("builtin:tui_small_box", "builtin:tui_can"),
        tmp_path / "x.json",
        NullViewer("off"),
    )
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await pilot.press("q")
        await pilot.pause()
        assert app.is_running
        assert "Not saved" in str(app.query_one("#editor-status").render())
        await pilot.press("q")
        await pilot.pause()
        assert not app.is_running
    assert not (tmp_path / "x.json").exists()


def test_scene_new_refuses_bad_input(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("teachbot.cli.teach.require_terminal", lambda: None)
    for args, message in [
        (["--reference", "no_such_model", "--object", "tui_can"], "no built-in model"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            main(["scene", "new", str(tmp_path / "a.json"), *args])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err
    (tmp_path / "b.json").write_text("{}")
    with pytest.raises(SystemExit) as exit_info:
        main(
            [
                "scene",
                "new",
                str(tmp_path / "b.json"),
                "--reference",
                "tui_book",
                "--object",
                "tui_can",
            ]
        )
    assert exit_info.value.code == 2 and "--force" in capsys.readouterr().err
