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


def test_new_objects_are_of_no_demos_family(make_app, db_path, monkeypatch):
    from tui_scenes import OBJECTS, REFERENCES, demo_sets

    from teachbot.datasets.objects import model_family
    from teachbot.store import Store
    from teachbot.teaching import TeachingSession
    from teachbot.tui.backend import TeachBackend

    with Store.open(db_path, create=False) as store:
        backend = TeachBackend(store, demo_sets=demo_sets)
        monkeypatch.setattr(backend, "object_names", lambda: [*REFERENCES, *OBJECTS])
        session = TeachingSession.start(store, "high above", "ada", demo_sets()[0].scenes, 3)
        demos = {model_family(s.reference.model) for s in session.demos} | {
            model_family(s.object.model) for s in session.demos
        }
        reference, obj = backend.default_new_objects(session)
    assert reference != obj
    assert not {model_family(reference), model_family(obj)} & demos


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


def _bare_scene(reference: str, obj: str, reference_rotation=(1.0, 0.0, 0.0, 0.0)):
    import numpy as np

    from teachbot.geometry import Pose
    from teachbot.scene import Placement, Scene

    return Scene(
        name="demo",
        reference=Placement(reference, Pose(np.zeros(3), np.array(reference_rotation))),
        object=Placement(obj, Pose(np.array([0.0, 0.0, 0.1]), np.array([1.0, 0, 0, 0]))),
    )


def _suggest(backend, monkeypatch, names, demos, neighbours=()):
    from types import SimpleNamespace

    monkeypatch.setattr(backend, "object_names", lambda: names)
    queries = [SimpleNamespace(scene=scene) for scene in neighbours]
    return backend.default_new_objects(SimpleNamespace(demos=demos, queries=queries))


def test_new_objects_resemble_the_demos_objects_not_only_their_kinds(db_path, monkeypatch):
    """A bottle on a book: a lid with a flat top and another bottle, not the pot lid whose
    only top face is its knob, nor the marker; a demo's instance rules out its family."""
    from teachbot.store import Store
    from teachbot.tui.backend import TeachBackend

    names = ["book", "pot_lid", "plate", "small_box_lid", "marker", "cleaner_bottle", "oil_bottle"]
    demo = _bare_scene("builtin:book@1.116x1.252x1.162", "builtin:cleaner_bottle@1.1x1.1x0.9")
    with Store.open(db_path, create=False) as store:
        backend = TeachBackend(store, demo_sets=lambda: [])
        assert _suggest(backend, monkeypatch, names, [demo]) == (
            "builtin:small_box_lid",
            "builtin:oil_bottle",
        )


def test_new_objects_follow_a_lying_reference_as_it_lies(db_path, monkeypatch):
    """A milk carton lying on its side offers a long box lying flat, not a tall one."""
    import numpy as np

    from teachbot.store import Store
    from teachbot.tui.backend import TeachBackend

    names = ["milk_carton", "juice_carton", "cereal_box", "cracker_box", "cup", "mug"]
    s = np.sqrt(0.5)
    with Store.open(db_path, create=False) as store:
        backend = TeachBackend(store, demo_sets=lambda: [])
        standing = _bare_scene("builtin:milk_carton", "builtin:cup")
        lying = _bare_scene("builtin:milk_carton", "builtin:cup", (s, s, 0.0, 0.0))
        assert _suggest(backend, monkeypatch, names, [standing])[0] == "builtin:juice_carton"
        assert _suggest(backend, monkeypatch, names, [lying])[0] == "builtin:cracker_box"


def test_neighbours_objects_are_offered_only_when_they_resemble_clearly_better(
    db_path, monkeypatch
):
    from teachbot.store import Store
    from teachbot.tui.backend import TeachBackend

    demo = _bare_scene("builtin:cereal_box@1.100x0.900x1.050", "builtin:mug@0.938x0.902x0.829")
    neighbour = _bare_scene("builtin:juice_carton", "builtin:cup")
    names = ["cereal_box", "mug", "juice_carton", "cup", "glass", "plate"]
    with Store.open(db_path, create=False) as store:
        backend = TeachBackend(store, demo_sets=lambda: [])
        assert _suggest(backend, monkeypatch, names, [demo]) == (
            "builtin:juice_carton",
            "builtin:cup",
        )
        # cup and glass resemble the mug about as well: the one the teacher has not seen wins
        assert _suggest(backend, monkeypatch, names, [demo], [neighbour]) == (
            "builtin:juice_carton",
            "builtin:glass",
        )
