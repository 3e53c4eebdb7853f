"""The rest of the teacher's list: q everywhere, the picked query's scenes, demo warnings,
built-in demo sets kept in the database, new objects, nothing cut at 80×24."""

from __future__ import annotations

from textual.widgets import OptionList
from tui_helpers import assert_nothing_cut, press, run_async, settle

from teachbot.tui.screens.placement import PlacementScreen
from teachbot.tui.screens.queries import QueriesScreen
from teachbot.tui.screens.start import StartScreen
from teachbot.tui.widgets import FitLabel, SceneCard


@run_async
async def test_q_quits_on_the_start_screen(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, StartScreen)
        await pilot.press("q")
        await pilot.pause()
        assert not app.is_running


@run_async
async def test_q_types_into_the_name_fields(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        app.screen.query_one("#relation").focus()
        await pilot.press("ctrl+u", "q")
        await pilot.pause()
        assert app.is_running and app.screen.query_one("#relation").value == "q"


@run_async
async def test_changing_an_answer_shows_that_querys_scenes(make_app):
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        await press(pilot, "enter", "enter", "enter", "y", "n", "y")
        assert isinstance(app.screen, QueriesScreen)
        neighbour = app.screen.query_one("#neighbour-card", SceneCard)
        await press(pilot, "tab")  # the answers list, on the last answer (query 3)
        assert neighbour.words.startswith("query 3:")
        await press(pilot, "up")
        assert neighbour.words.startswith("query 2:")
        query = app.session.queries[1]
        assert neighbour.query_one("ScenePicture")._scene is query.scene
        await press(pilot, "y")  # changed; still showing query 2
        assert app.session.queries[1].answer is True
        assert neighbour.words.startswith("query 2:")
        await press(pilot, "escape")  # back to the current query
        assert not neighbour.words.startswith("query")


def start_screen_titles(app) -> list[str]:
    demo_list = app.screen.query_one("#demo-sets", OptionList)
    return [str(demo_list.get_option_at_index(i).prompt) for i in range(demo_list.option_count)]


@run_async
async def test_second_start_reads_the_demo_sets_from_the_database(
    backend, db_path, new_server_location, monkeypatch
):
    from tui_scenes import SEARCH_OPTIONS, demo_sets

    from teachbot.store import Store
    from teachbot.store import demo_sets as stored
    from teachbot.store.copying import copy_database
    from teachbot.tui import TeachApp, TeachBackend, TeachOptions
    from teachbot.viewer import NullViewer

    location = db_path
    if backend == "postgresql":  # the same small knowledge base on the server
        location = new_server_location("demos")
        with Store.open(db_path, create=False) as source:
            copy_database(source, location)
    calls = []

    def generate(per_relation=3, seed=0):
        calls.append(per_relation)
        return [stored.BuiltinDemos(d.relation, tuple(d.scenes)) for d in demo_sets()]

    def never(per_relation=3, seed=0):
        raise AssertionError("the dataset was generated again")

    expected = [d.title for d in demo_sets()]
    for generator in (generate, never):  # the first start makes them, the second reads them
        monkeypatch.setattr(stored, "generate", generator)
        with Store.open(location, create=False) as store:
            options = TeachOptions(teacher="ada", search_options=SEARCH_OPTIONS, neighbours=3)
            app = TeachApp(TeachBackend(store), NullViewer(), options)
            async with app.run_test(size=(80, 24)) as pilot:
                await settle(pilot)
                assert isinstance(app.screen, StartScreen)
                assert start_screen_titles(app) == expected
                scenes = app.screen._demo_sets[0].scenes
                assert [s.to_json() for s in scenes] == [s.to_json() for s in demo_sets()[0].scenes]
    assert calls == [3]


def test_demos_of_different_relations_are_warned_about(make_app, db_path):
    from tui_scenes import demo_sets

    from teachbot.store import Store
    from teachbot.tui.backend import TeachBackend

    sets = demo_sets()
    with Store.open(db_path, create=False) as store:
        backend = TeachBackend(store, demo_sets=demo_sets)
        mixed = [sets[0].scenes[0], sets[1].scenes[0]]
        warning = backend.demo_warning(mixed)
        assert warning is not None and "high above" in warning and "diagonal" in warning
        assert backend.default_relation_name(mixed) == "new relation"
        assert backend.default_relation_name(sets[0].scenes) == "high above"
        # Unnamed demos are judged by the prior metric: two scenes of D of different
        # relations look like different relations, two of one relation do not.
        ids = store.scene_ids(in_database=True)
        relations = store.scene_relations(ids)
        on_top = [store.scene(i) for i, r in zip(ids, relations, strict=True) if r == "on top"]
        beside = [store.scene(i) for i, r in zip(ids, relations, strict=True) if r == "next to"]
        for scene in (*on_top, *beside):
            scene.relation = None
        warning = backend.demo_warning([on_top[0], beside[0]])
        assert warning is not None and "look like different relations" in warning
        assert "'on top'" in warning and "'next to'" in warning
        assert backend.demo_warning(on_top[:2]) is None


def test_new_objects_are_in_none_of_the_sessions_scenes(make_app, db_path, monkeypatch):
    from tui_scenes import OBJECTS, REFERENCES, demo_sets

    from teachbot.store import Store
    from teachbot.teaching import TeachingSession
    from teachbot.tui.backend import TeachBackend

    with Store.open(db_path, create=False) as store:
        backend = TeachBackend(store, demo_sets=demo_sets)
        monkeypatch.setattr(backend, "object_names", lambda: [*REFERENCES, *OBJECTS])
        session = TeachingSession.start(store, "high above", "ada", demo_sets()[0].scenes, 3)
        scenes = [*session.demos, *(q.scene for q in session.queries)]
        used = {s.reference.model for s in scenes} | {s.object.model for s in scenes}
        reference, obj = backend.default_new_objects(session)
        free = {f"builtin:{n}" for n in (*REFERENCES, *OBJECTS)} - used
        assert reference != obj
        assert {reference, obj} & used == {reference, obj} - free  # new ones whenever any is


@run_async
async def test_nothing_is_cut_at_80x24(make_app):
    from tui_scenes import demo_sets

    sets = demo_sets()
    for scene in sets[0].scenes:
        scene.name = "a scene with a name far too long for any column " * 2
    app = make_app(relation="a relation whose name is much longer than the screen is wide")
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        assert_nothing_cut(app.screen)
        await press(pilot, "enter")
        app.screen.query_one("#relation").value = "a relation whose name is much longer than wide"
        await press(pilot, "enter", "enter", "y", "n")
        assert isinstance(app.screen, QueriesScreen)
        assert_nothing_cut(app.screen)
        await press(pilot, *["y"] * len(app.session.queries), "enter", "enter")
        assert isinstance(app.screen, PlacementScreen)
        assert_nothing_cut(app.screen)
        title = app.screen.query_one("#placement-title", FitLabel)
        assert "…" in str(title.render()) and str(title.render()).endswith("holds")
        await press(pilot, "p")
        assert_nothing_cut(app.screen)


def test_new_objects_are_of_families_no_scene_of_the_session_shows(db_path, monkeypatch):
    """A demo of an instance (``builtin:mug@…``) rules out the whole family, not one spec."""
    from types import SimpleNamespace

    from teachbot.store import Store
    from teachbot.tui.backend import TeachBackend

    def scene(reference: str, obj: str) -> SimpleNamespace:
        return SimpleNamespace(
            reference=SimpleNamespace(model=reference), object=SimpleNamespace(model=obj)
        )

    demo = scene("builtin:cereal_box@1.100x0.900x1.050", "builtin:mug@0.938x0.902x0.829")
    neighbour = scene("builtin:tea_box@1.057x0.797x0.661", "builtin:cup@1.000x1.000x0.900")
    session = SimpleNamespace(demos=[demo], queries=[SimpleNamespace(scene=neighbour)])
    with Store.open(db_path, create=False) as store:
        backend = TeachBackend(store, demo_sets=lambda: [])
        names = ["cereal_box", "plate", "mug", "tea_box", "cup", "shoe_box", "glass"]
        monkeypatch.setattr(backend, "object_names", lambda: names)
        reference, obj = backend.default_new_objects(session)
    assert (reference, obj) == ("builtin:shoe_box", "builtin:glass")  # same kinds, new families
