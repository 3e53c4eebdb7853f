"""`teachbot models`, `sessions delete`, `sessions show` numbering; identical scenes."""

from __future__ import annotations

import json

import pytest
from tui_scenes import SEARCH_OPTIONS, demo_sets

from teachbot.geometry import load_model
from teachbot.store import Store
from teachbot.teaching import TeachingSession, content_hash
from tests.viewer.test_viewer_cli import run  # teachbot ARGS in-process: code, out, err


def finished_session(store: Store, relation: str = "high above", scenes=None) -> int:
    session = TeachingSession.start(store, relation, "ada", scenes or demo_sets()[0].scenes, 3)
    while session.current is not None:
        session.answer(True)
    session.decide()
    session.imitate(
        load_model("builtin:tui_small_box"), load_model("builtin:tui_cup"), SEARCH_OPTIONS
    )
    session.score(1.0)
    session.finish()
    return session.id


def test_models_lists_the_built_in_models(capsys):
    code, out, _ = run(capsys, "models", "--json")
    assert code == 0
    rows = json.loads(out)
    names = {row["name"] for row in rows}
    assert {"cereal_box", "tui_cup"} <= names  # the library and models registered later
    cereal = next(row for row in rows if row["name"] == "cereal_box")
    assert cereal["spec"] == "builtin:cereal_box" and cereal["kind"] == "box"
    assert cereal["size"] == pytest.approx(list(load_model("builtin:cereal_box").extents), 1e-3)
    code, out, _ = run(capsys, "models")
    assert code == 0 and "cereal_box" in out and "box" in out


def test_delete_removes_a_session_and_what_only_it_used(db_path, capsys):
    with Store.open(db_path, create=False) as store:
        before_scenes = set(store.scene_ids(in_database=False))
        before_labels = store.count("labels")
        kept = finished_session(store, "diagonal", demo_sets()[1].scenes)
        gone = finished_session(store)
        demos = store.session_row(gone)["demos"]
        assert set(demos) <= set(store.scene_ids(in_database=True))
    code, _, err = run(capsys, "sessions", "delete", str(gone), "--db", str(db_path), "--yes")
    assert code == 0, err
    # its 3 demos and its placement, scored good (a scene since issue 16)
    assert f"deleted session {gone}" in err and "4 scenes of its own" in err
    with Store.open(db_path, create=False) as store:
        assert store.session_ids() == [kept]
        assert not set(demos) & set(store.scene_ids(in_database=False))
        assert store.query("SELECT COUNT(*) FROM labels WHERE session_id = ?", (gone,))[0][0] == 0
        assert store.results(gone) == []
        assert not store.query("SELECT id FROM scenes WHERE session_id = ?", (gone,))
        # The other session and the base dataset are untouched.
        assert store.results(kept) and store.session_row(kept)["status"] == "finished"
        assert before_scenes <= set(store.scene_ids(in_database=False))
        assert store.count("labels") > before_labels
    code, _, err = run(capsys, "sessions", "delete", str(gone), "--db", str(db_path), "--yes")
    assert code == 2 and "no session" in err


def test_delete_asks_unless_yes(db_path, capsys):
    with Store.open(db_path, create=False) as store:
        session_id = TeachingSession.start(store, "high above", "ada", demo_sets()[0].scenes, 3).id
    # stdin is not a terminal here: without --yes nothing is deleted, and it says why.
    code, _, err = run(capsys, "sessions", "delete", str(session_id), "--db", str(db_path))
    assert code == 2 and "--yes" in err
    with Store.open(db_path, create=False) as store:
        assert store.session_ids() == [session_id]


def test_a_demo_used_by_another_session_is_kept(db_path, capsys):
    scenes = demo_sets()[0].scenes
    with Store.open(db_path, create=False) as store:
        first = finished_session(store, scenes=scenes)
        second = finished_session(store, scenes=scenes)  # the same demos: reused
        assert store.session_row(second)["demos"] == store.session_row(first)["demos"]
    run(capsys, "sessions", "delete", str(first), "--db", str(db_path), "--yes")
    with Store.open(db_path, create=False) as store:
        demos = store.session_row(second)["demos"]
        assert set(demos) <= set(store.scene_ids(in_database=True))


def test_teaching_the_same_demos_twice_stores_them_once_and_never_asks_about_them(db_path):
    scenes = demo_sets()[0].scenes
    with Store.open(db_path, create=False) as store:
        first = finished_session(store, scenes=scenes)
        count = len(store.scene_ids(in_database=False))
        session = TeachingSession.start(store, "high above", "bo", scenes, 3)
        assert len(store.scene_ids(in_database=False)) == count  # nothing stored again
        assert session.demo_ids == store.session_row(first)["demos"]
        demo_hashes = {content_hash(scene) for scene in scenes}
        for query in session.queries:
            assert query.scene_id not in session.demo_ids
            assert content_hash(query.scene) not in demo_hashes
            assert query.distance > 0


def test_identical_demos_in_one_set_count_once(db_path):
    scenes = demo_sets()[0].scenes
    with Store.open(db_path, create=False) as store:
        session = TeachingSession.start(store, "high above", "ada", [*scenes, scenes[0]], 3)
        assert len(session.demo_ids) == len(scenes)


def test_sessions_show_numbers_from_one(db_path, capsys):
    with Store.open(db_path, create=False) as store:
        session_id = finished_session(store)
    code, out, _ = run(capsys, "sessions", "show", str(session_id), "--db", str(db_path))
    assert code == 0
    queries = out[out.index("Queries") :]
    first_row = next(line for line in queries.splitlines() if line.startswith("│"))
    assert first_row.split("│")[1].strip() == "1"  # query 1, not 0
    assert first_row.split("│")[2].strip() == "1"  # of demo 1
    assert "good (1)" in out


def test_sessions_list_rows_fit_80_columns(db_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    with Store.open(db_path, create=False) as store:
        TeachingSession.start(
            store,
            "a relation with a very long name indeed",
            "a teacher called ada",
            demo_sets()[0].scenes,
            3,
        )
    code, out, _ = run(capsys, "sessions", "list", "--db", str(db_path))
    assert code == 0
    rows = [line for line in out.splitlines() if line.strip()]
    assert len(rows) == 3  # title, header, one line for the session
    assert all(len(line) <= 80 for line in rows)
    assert "…" in rows[2] and rows[2].lstrip().startswith("1")
