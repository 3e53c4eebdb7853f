"""The placement screen: progress of every phase, cancel, browsing, finishing without placing."""

from __future__ import annotations

import asyncio
import time

from tui_helpers import press, run_async, settle

from teachbot.imitation import SearchResult, SearchStage
from teachbot.store import Store
from teachbot.tui.records import Placed
from teachbot.tui.screens.placement import PlacementScreen
from teachbot.tui.screens.summary import SummaryScreen
from teachbot.tui.widgets import FitLabel, SceneCard


async def to_placement(pilot) -> None:
    await settle(pilot)
    await press(pilot, "enter", "enter", "enter")
    await press(pilot, *["y"] * len(pilot.app.session.queries), "enter", "enter")
    assert isinstance(pilot.app.screen, PlacementScreen)


def slow_search(calls: list):
    """A stand-in for `TeachBackend.place`: describes, then walks, until cancelled."""

    def place(session, reference_spec, object_spec, options, progress, cancel, stage):
        calls.append(time.perf_counter())
        stage(SearchStage("grid", 0, 400))
        for done in range(0, 401, 40):
            if cancel.is_set():
                break
            progress(done, 400)
            time.sleep(0.05)
        checked = 0
        while not cancel.is_set() and checked < 10_000:
            stage(SearchStage("feasible", checked, 10_000, 0, 20))
            checked += 1
            time.sleep(0.01)
        search = SearchResult(poses=[], evaluated=400, seconds=1.0, cancelled=cancel.is_set())
        return Placed(search, None, None, reference_spec, object_spec)

    return place


@run_async
async def test_every_phase_shows_progress_and_esc_cancels(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        calls: list = []
        app.backend.place = slow_search(calls)
        await pilot.press("p")
        # Read the line every 50 ms through the grid phase and into the feasibility walk
        # (at most 15 s: a loaded machine runs the stand-in's sleeps late, not differently).
        lines: list[str] = []
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline:
            await asyncio.sleep(0.05)
            lines.append(app.screen.query_one("#search-line", FitLabel).text)
            walking = [line for line in lines if line.startswith("checking poses")]
            if len(set(walking)) >= 6:
                break
        assert any(line.startswith("describing poses") and "left" in line for line in lines)
        assert walking, lines
        assert "found" in walking[-1] and "≤" in walking[-1]  # time left, an upper bound
        # The line keeps changing while the walk runs (counts and the elapsed time).
        assert len(set(walking)) >= 6, walking
        assert "settled onto its support" in str(app.screen.query_one("#placement-status").render())
        await pilot.press("escape")
        await settle(pilot)
        status = str(app.screen.query_one("#placement-status").render())
        assert status.startswith("Search cancelled") and "failed" not in status
        assert app.screen.cancel_seconds is not None
        assert not app.screen.query_one("#search-line").display
        # Keys work again at once: a second search starts.
        await pilot.press("p")
        await asyncio.sleep(0.1)
        assert len(calls) == 2
        await pilot.press("escape")
        await settle(pilot)


@run_async
async def test_browsing_the_feasible_poses_scores_the_one_shown(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        await press(pilot, "p")
        poses = app.screen.result.search.poses
        assert len(poses) == 2
        card = app.screen.query_one("#result-card", SceneCard)
        assert card.words.startswith("placement 1 of 2")
        first_picture = card.query_one("ScenePicture").shown
        await press(pilot, "right")
        assert card.words.startswith("placement 2 of 2")
        assert card.query_one("ScenePicture").shown is not first_picture
        await press(pilot, "left", "left")  # wraps around
        assert card.words.startswith("placement 2 of 2")
        session_id = app.session.id
        await press(pilot, "h")
        assert isinstance(app.screen, SummaryScreen)
        assert "half right (½)" in str(app.screen.query_one("#summary-saved").render())
    with Store.open(db_path, create=False) as store:
        (result,) = store.results(session_id)
        assert result["score"] == 0.5
        assert result["pose"]["translation"] == poses[1].pose.to_json()["translation"]
        assert abs(result["loss"] - poses[1].loss) < 1e-9


@run_async
async def test_a_placement_unlike_the_demos_says_so(make_app, monkeypatch):
    import dataclasses

    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        status = app.screen.query_one("#placement-status")
        await press(pilot, "p")
        assert "as the demos' objects did" not in str(status.render())
        place = app.backend.place

        def unmatched(*args, **kwargs):
            placed = place(*args, **kwargs)
            return dataclasses.replace(
                placed, search=dataclasses.replace(placed.search, matched=False)
            )

        monkeypatch.setattr(app.backend, "place", unmatched)
        await press(pilot, "p")
        assert "No pose rests as the demos' objects did" in str(status.render())


@run_async
async def test_searching_again_keeps_one_result(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        await press(pilot, "p", "p", "p")
        session_id = app.session.id
        await press(pilot, "w")
    with Store.open(db_path, create=False) as store:
        (result,) = store.results(session_id)
        assert result["score"] == 0.0


@run_async
async def test_finishing_without_placing_saves_demos_and_answers(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        queries = len(app.session.queries)
        await press(pilot, "p", "f")  # shown, not scored: dropped
        assert isinstance(app.screen, SummaryScreen)
        saved = str(app.screen.query_one("#summary-saved").render())
        assert "Finished without a placement" in saved and "joined the database" in saved
        session_id = app.session.id
    with Store.open(db_path, create=False) as store:
        row = store.session_row(session_id)
        assert row["status"] == "finished"
        assert set(row["demos"]) <= set(store.scene_ids(in_database=True))
        assert store.results(session_id) == []
        teacher = store.query(
            "SELECT COUNT(*) FROM labels WHERE session_id = ? AND source = 'teacher'", (session_id,)
        )[0][0]
        assert teacher == 3 * queries + 3


@run_async
async def test_finishing_without_placing_after_a_resume(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        await press(pilot, "q")
        session_id = app.session.id
    app = make_app(resume=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, PlacementScreen)
        await press(pilot, "f")
        assert isinstance(app.screen, SummaryScreen)
    with Store.open(db_path, create=False) as store:
        assert store.session_row(session_id)["status"] == "finished"


@run_async
async def test_esc_frees_the_screen_even_during_a_long_check(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        calls: list = []

        def stuck(session, reference_spec, object_spec, options, progress, cancel, stage):
            calls.append(1)
            stage(SearchStage("feasible", 0, 100, 0, 20))
            time.sleep(1.5)  # one stability test of a big object, deaf to the cancel
            search = SearchResult(poses=[], evaluated=10, seconds=1.5, cancelled=cancel.is_set())
            return Placed(search, None, None, reference_spec, object_spec)

        app.backend.place = stuck
        await pilot.press("p")
        await asyncio.sleep(0.3)
        await pilot.press("escape")
        await pilot.pause()
        # At once, not after the check: the screen says so and takes keys again.
        assert str(app.screen.query_one("#placement-status").render()).startswith(
            "Search cancelled"
        )
        assert app.screen.cancel_seconds is not None and app.screen.cancel_seconds < 1.0
        await pilot.press("p")  # a new search starts while the old thread finishes
        await pilot.pause()
        assert len(calls) == 2
        await settle(pilot)
        # Only the newer search's outcome is shown.
        assert app.screen.result is not None and app.screen.watch.cancelled_at is None


@run_async
async def test_the_search_thread_ends_within_a_second_of_esc_mid_settling(make_app, monkeypatch):
    """The real search, each collision check made to take 50 ms: settling a pose from high
    up takes seconds, and esc in the middle of it used to wait for the whole drop."""
    from tui_scenes import SEARCH_OPTIONS

    from teachbot.imitation import Grid, physics

    collide, calls = physics.in_collision, []

    def slow_collision(*args):
        calls.append(time.perf_counter())
        time.sleep(0.05)
        return collide(*args)

    high = Grid(x=(-0.10, 0.10), y=(-0.10, 0.10), z=(0.0, 0.30), step=0.05)  # up to 30 cm
    options = SEARCH_OPTIONS.replace(grid=high, require_support=True, support_tolerance=0.3)
    app = make_app(search_options=options)
    async with app.run_test(size=(80, 24)) as pilot:
        await to_placement(pilot)
        monkeypatch.setattr(physics, "in_collision", slow_collision)
        place, returned = app.backend.place, []

        def timed_place(*args, **kwargs):
            try:
                return place(*args, **kwargs)
            finally:
                returned.append(time.perf_counter())  # the search thread's work is done

        monkeypatch.setattr(app.backend, "place", timed_place)
        await pilot.press("p")
        screen = app.screen
        for _ in range(400):  # until the walk is a few collision checks in
            await asyncio.sleep(0.02)
            if screen.watch.phase == "feasible" and len(calls) >= 3:
                break
        assert screen.watch.phase == "feasible"
        pressed = time.perf_counter()
        await pilot.press("escape")
        await settle(pilot)
        assert returned and returned[0] - pressed < 1.0
        assert str(screen.query_one("#placement-status").render()).startswith("Search cancelled")
