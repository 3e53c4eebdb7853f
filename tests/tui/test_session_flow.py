"""Whole teaching sessions driven with keys only, checked against the database."""

from __future__ import annotations

from tui_helpers import press, run_async, settle
from tui_scenes import SEARCH_OPTIONS

from teachbot.geometry import tilt_degrees
from teachbot.imitation import SearchOptions
from teachbot.store import Store
from teachbot.tui.screens.decision import DecisionScreen
from teachbot.tui.screens.placement import PlacementScreen
from teachbot.tui.screens.queries import QueriesScreen
from teachbot.tui.screens.start import StartScreen
from teachbot.tui.screens.summary import SummaryScreen


async def start_first_demo_set(pilot) -> None:
    """On the start screen: the first built-in demo set, its relation name, the teacher."""
    await settle(pilot)
    assert isinstance(pilot.app.screen, StartScreen)
    await press(pilot, "enter", "enter", "enter")
    assert isinstance(pilot.app.screen, QueriesScreen)


def text_of(screen, selector: str) -> str:
    return str(screen.query_one(selector).render())


@run_async
async def test_whole_session_keeping_the_prior(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        queries = len(app.session.queries)
        assert queries > 0
        assert "query 1 of" in text_of(app.screen, "#query-count")
        # Every answer yes, half of them with Prodigy's alias.
        await press(pilot, *["y" if i % 2 else "a" for i in range(queries)])
        assert app.session.finished_asking
        await press(pilot, "enter")
        assert isinstance(app.screen, DecisionScreen)
        assert app.screen.decision.use_prior
        assert "Prior metric kept" in text_of(app.screen, "#decision-status")
        await press(pilot, "enter")
        assert isinstance(app.screen, PlacementScreen)
        await press(pilot, "p")
        assert app.screen.result.scene is not None
        await press(pilot, "g")
        assert isinstance(app.screen, SummaryScreen)
        assert "joined the database" in text_of(app.screen, "#summary-saved")
        session_id = app.session.id
    # Each query's demo and neighbour went to the viewer, then the result.
    shown = app.viewer.shown
    assert shown[0] == ("scenes", ["demo 1 of 3", "neighbour 1 of demo 1"])
    assert len([s for s in shown if s[0] == "scenes"]) == queries
    assert shown[-1] == ("result", ["best placement"])

    with Store.open(db_path, create=False) as store:
        row = store.session_row(session_id)
        assert row["status"] == "finished"
        assert row["relation"] == "high above" and row["teacher"] == "ada"
        assert row["decision"] == "prior" and row["eps_nn"] == 1.0
        assert [q["answer"] for q in store.queries(session_id)] == ["yes"] * queries
        results = store.results(session_id)
        assert len(results) == 1 and results[0]["score"] == 1.0
        assert set(row["demos"]) <= set(store.scene_ids(in_database=True))
        teacher = store.query(
            "SELECT COUNT(*) FROM labels WHERE session_id = ? AND source = 'teacher'", (session_id,)
        )[0][0]
        # demo–neighbour answers, demo–demo pairs, and the placement scored good against
        # each demo and each neighbour answered yes (here: all of them)
        assert teacher == 3 * queries + 3 + 3 + queries

    # The review screen (teachbot teach --review) lists it.
    app = make_app(review=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert app.screen.query_one("#session-table").row_count == 1
        details = text_of(app.screen, "#session-details")
        assert "'high above' taught by ada" in details and "good (1)" in details
        await press(pilot, "enter")  # the session's queries and answers
        table = app.screen.query_one("#detail-queries")
        assert table.row_count == queries
        assert {table.get_row_at(i)[4] for i in range(queries)} == {"yes"}
        await press(pilot, "escape", "escape")
        assert isinstance(app.screen, StartScreen)


@run_async
async def test_whole_session_learning_a_local_metric(make_app, db_path, tmp_path, monkeypatch):
    import trimesh

    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(tmp_path / "cube.stl")
    monkeypatch.chdir(tmp_path)
    # The placement as `teachbot teach` searches it: the demos' tilts, settled, at rest.
    placement = SearchOptions.placement()
    app = make_app(
        search_options=SEARCH_OPTIONS.replace(
            match_tilt=placement.match_tilt,
            require_support=placement.require_support,
            require_stable=placement.require_stable,
        )
    )
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        queries = len(app.session.queries)
        await press(pilot, *["n" if i % 2 else "x" for i in range(queries)])
        await press(pilot, "enter")
        assert isinstance(app.screen, DecisionScreen)
        assert not app.screen.decision.use_prior
        assert "Local metric learned" in text_of(app.screen, "#decision-status")
        await press(pilot, "enter")
        assert isinstance(app.screen, PlacementScreen)
        # The object from a mesh file: tab past the reference list and file, the object
        # list, into the object's file field; enter places.
        await press(pilot, "tab", "tab", "tab", "tab")
        await pilot.press(*"cube.stl")
        await press(pilot, "enter")
        assert app.screen.result.scene.object.model == "cube.stl"
        placed = app.screen.result.scene.object.pose
        demo_tilts = app.session.demo_tilts()
        assert min(abs(float(tilt_degrees(placed.rotation_matrix)) - t) for t in demo_tilts) <= 10
        await press(pilot, "escape", "h")
        assert isinstance(app.screen, SummaryScreen)
        session_id = app.session.id

    with Store.open(db_path, create=False) as store:
        row = store.session_row(session_id)
        assert row["status"] == "finished"
        assert row["decision"] == "local" and row["eps_nn"] == 0.0
        assert row["local_metric_id"] is not None
        (result,) = store.results(session_id)
        assert result["score"] == 0.5 and result["metric_id"] == row["local_metric_id"]
        assert result["object_model"].endswith("cube.stl")


@run_async
async def test_undo_skip_and_changing_an_earlier_answer(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        session_id = app.session.id
        await press(pilot, "y", "n")
        await press(pilot, "backspace")  # undo the "no"
        assert [q.answer for q in app.session.queries[:2]] == [True, None]
        assert "query 2 of" in text_of(app.screen, "#query-count")
        await press(pilot, "u")  # undo the "yes" too
        assert app.session.queries[0].answer is None
        await press(pilot, "y", "space", "n")  # yes, skip, no
        assert "ε_NN so far 50%" in text_of(app.screen, "#eps-so-far")
        # Change the first answer from the answers list: tab, top row, "no", back.
        await press(pilot, "tab", "up", "up", "n", "escape")
        assert app.session.queries[0].answer is False
        assert "ε_NN so far 0%" in text_of(app.screen, "#eps-so-far")
        await press(pilot, "n")  # back on the queries: answers the current query

    with Store.open(db_path, create=False) as store:
        answers = [q["answer"] for q in store.queries(session_id)]
        assert answers[:4] == ["no", "skipped", "no", "no"]


@run_async
async def test_quitting_midway_then_resuming_from_the_start_screen(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        session_id = app.session.id
        queries = len(app.session.queries)
        await press(pilot, "y", "n", "q")
    assert app.return_code is not None or not app.is_running

    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert "r resumes" in text_of(app.screen, "#resume-offer")
        await press(pilot, "r")
        assert isinstance(app.screen, QueriesScreen)
        assert app.session.id == session_id
        assert "query 3 of" in text_of(app.screen, "#query-count")
        await press(pilot, *["y"] * (queries - 2), "enter", "enter", "p", "w")
        assert isinstance(app.screen, SummaryScreen)

    with Store.open(db_path, create=False) as store:
        assert store.session_row(session_id)["status"] == "finished"
        assert [q["answer"] for q in store.queries(session_id)][:2] == ["yes", "no"]
        assert store.results(session_id)[0]["score"] == 0.0


@run_async
async def test_resume_option_opens_on_the_unfinished_session(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        await press(pilot, "y")
    app = make_app(resume=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, QueriesScreen)
        assert "query 2 of" in text_of(app.screen, "#query-count")


@run_async
async def test_demos_option_opens_on_the_first_query(make_app):
    from tui_scenes import demo_sets

    demos = demo_sets()[1].scenes
    app = make_app(demos=demos, relation="diagonal")
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, QueriesScreen)
        assert app.session.relation == "diagonal"
        assert "query 1 of" in text_of(app.screen, "#query-count")


@run_async
async def test_loading_demo_files_typed_on_the_start_screen(make_app, tmp_path, monkeypatch):
    from tui_scenes import demo_sets

    from teachbot.scene import save_scene

    folder = tmp_path / "demos"
    folder.mkdir()
    for scene in demo_sets()[1].scenes:
        save_scene(scene, folder / f"{scene.name}.json")
    monkeypatch.chdir(tmp_path)
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await press(pilot, "tab")
        await pilot.press(*"nowhere")
        await press(pilot, "enter")
        assert "no such file or folder" in text_of(app.screen, "#start-status")
        await press(pilot, "ctrl+u")
        await pilot.press(*"demos")
        await press(pilot, "enter")
        assert "Loaded 3 scene(s)" in text_of(app.screen, "#start-status")
        await press(pilot, "enter", "enter")  # relation (from the files), teacher
        assert isinstance(app.screen, QueriesScreen)
        assert app.session.relation == "diagonal"


@run_async
async def test_cancelling_a_placement(make_app):
    from teachbot.imitation import Grid

    # A fine grid of many rotations in small slabs (about 600,000 poses, seconds on a fast
    # machine), so that esc arrives while the search runs.
    rotations = 16
    search = SearchOptions(grid=Grid(step=0.01), rotations=rotations, workers=1, chunk=64)
    app = make_app(search_options=search)
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        await press(pilot, *["y"] * len(app.session.queries), "enter", "enter")
        assert isinstance(app.screen, PlacementScreen)
        await pilot.press("p")
        await pilot.press("escape")
        await settle(pilot)
        result = app.screen.result
        assert result.search.cancelled
        assert result.search.evaluated < rotations * result.search.grid.count
        status = text_of(app.screen, "#placement-status")
        assert "cancelled" in status.lower()


@run_async
async def test_back_from_the_decision_to_change_an_answer(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        queries = len(app.session.queries)
        await press(pilot, *["y"] * queries, "enter")
        assert app.screen.decision.use_prior
        # Back, change the last answer to "no" twice over: ε_NN drops below the threshold.
        await press(pilot, "b")
        assert isinstance(app.screen, QueriesScreen)
        await press(pilot, "tab", "n", "up", "n", "escape", "enter")
        assert isinstance(app.screen, DecisionScreen)
        assert not app.screen.decision.use_prior
        session_id = app.session.id

    with Store.open(db_path, create=False) as store:
        row = store.session_row(session_id)
        assert row["decision"] == "local" and row["eps_nn"] == (queries - 2) / queries


@run_async
async def test_quitting_before_the_score_then_scoring_after_resuming(make_app, db_path):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start_first_demo_set(pilot)
        await press(pilot, *["y"] * len(app.session.queries), "enter", "enter", "p", "q")
        session_id = app.session.id
    app = make_app(resume=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, PlacementScreen)
        assert "Before you left" in text_of(app.screen, "#placement-status")
        await press(pilot, "g")
        assert isinstance(app.screen, SummaryScreen)

    with Store.open(db_path, create=False) as store:
        assert store.session_row(session_id)["status"] == "finished"
        (result,) = store.results(session_id)
        assert result["score"] == 1.0


@run_async
async def test_a_lost_3d_view_is_reported_and_teaching_goes_on(make_app):
    from teachbot.viewer import NullViewer

    class LosingViewer(NullViewer):
        def __init__(self) -> None:
            super().__init__(message=None)
            self.url = "http://127.0.0.1:7000/static/"

        def show_scenes(self, scenes, captions=None, columns=None) -> None:
            self.message = "the meshcat server stopped"

    app = make_app()
    app.viewer = LosingViewer()
    async with app.run_test(size=(80, 24), notifications=True) as pilot:
        await settle(pilot)
        assert "http://127.0.0.1:7000/static/" in text_of(app.screen, "#viewer-line")
        await start_first_demo_set(pilot)
        await press(pilot, "y")
        messages = [n.message for n in app._notifications]
        assert messages.count("3-D view: the meshcat server stopped") == 1
        assert app.session.queries[0].answer is True


@run_async
async def test_demos_that_cannot_start_a_session_fall_back_to_the_start_screen(make_app):
    from tui_scenes import demo_sets

    app = make_app(demos=demo_sets()[0].scenes, relation="   ")  # a blank name is refused
    async with app.run_test(size=(80, 24), notifications=True) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, StartScreen)
        assert any("relation" in n.message for n in app._notifications)


@run_async
async def test_a_session_finished_elsewhere_is_reported_not_fatal(make_app):
    from teachbot.teaching import TeachingSession

    app = make_app()
    async with app.run_test(size=(80, 24), notifications=True) as pilot:
        await start_first_demo_set(pilot)
        other = TeachingSession.resume(app.backend.store, app.session.id)  # another window
        for _ in other.queries:
            other.answer(True)
        other.finish()
        await press(pilot, "y")
        assert any("finished" in n.message for n in app._notifications)
        assert app.is_running and isinstance(app.screen, QueriesScreen)
