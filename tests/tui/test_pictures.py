"""Pictures and words in the teaching app: both scenes of a query, the placement."""

from __future__ import annotations

from tui_helpers import press, run_async, settle

from teachbot.tui.pictures import ScenePicture
from teachbot.tui.screens.placement import PlacementScreen
from teachbot.tui.screens.queries import QueriesScreen
from teachbot.tui.widgets import SceneCard

TILTS = ("standing", "leaning", "lying", "upside down", "tipped over")


def assert_picture(card: SceneCard) -> None:
    picture = card.query_one(ScenePicture)
    assert picture.shown is not None, "no picture drawn"
    assert picture.shown.width >= 16 and picture.shown.height >= 16
    image = picture.query_one(".picture")
    assert image.display and image.image is picture.shown
    # Non-empty: the half blocks carry the scene's colours, not only the white background.
    colours = picture.shown.getcolors(maxcolors=1 << 16)
    assert colours is not None and len(colours) > 10


@run_async
async def test_both_scenes_of_a_query_have_a_picture_and_words(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await press(pilot, "enter", "enter", "enter")
        assert isinstance(app.screen, QueriesScreen)
        demo = app.screen.query_one("#demo-card", SceneCard)
        neighbour = app.screen.query_one("#neighbour-card", SceneCard)
        for card in (demo, neighbour):
            assert_picture(card)
            words = card.words
            assert any(tilt in words for tilt in TILTS)
            assert "the reference" in words and "blue:" in words and "red:" in words
        # Side by side at 80×24: the two pictures share the rows, each ~half the width.
        left = demo.query_one(ScenePicture).region
        right = neighbour.query_one(ScenePicture).region
        assert left.y == right.y and left.right <= right.x
        assert left.width >= 30 and left.height >= 6
        # The next query shows the next neighbour's picture.
        before = neighbour.query_one(ScenePicture).shown
        await press(pilot, "y")
        assert neighbour.query_one(ScenePicture).shown is not before
        assert_picture(neighbour)


@run_async
async def test_pictures_are_cached_per_scene(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await press(pilot, "enter", "enter", "enter")
        drawn = app.pictures.renders
        assert drawn == 2
        await press(pilot, "y", "u")  # forward and back to the same query
        # The demo stays and the first neighbour comes back: at most the second is new.
        assert app.pictures.renders <= drawn + 1


@run_async
async def test_placement_shows_the_demo_and_the_result(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await press(pilot, "enter", "enter", "enter")
        await press(pilot, *["y"] * len(app.session.queries), "enter", "enter")
        assert isinstance(app.screen, PlacementScreen)
        assert_picture(app.screen.query_one("#demo-card", SceneCard))
        result = app.screen.query_one("#result-card", SceneCard)
        assert result.query_one(ScenePicture).shown is None  # nothing placed yet
        await press(pilot, "p")
        assert app.screen.result.scene is not None
        assert_picture(result)
        assert any(tilt in result.words for tilt in TILTS)


@run_async
async def test_pictures_can_be_turned_off(make_app, monkeypatch):
    monkeypatch.setenv("TEACHBOT_PICTURES", "off")
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await press(pilot, "enter", "enter", "enter")
        card = app.screen.query_one("#demo-card", SceneCard)
        assert not card.query(".picture")
        assert app.pictures.renders == 0
        assert "the reference" in card.words
