"""``teachbot db import`` merges and recognises duplicates; old schemas are migrated."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from standin import block_scene, line_descriptors, make_store
from standin import run_main as run

from teachbot.errors import InputError
from teachbot.store import APPLICATION_ID, SCHEMA_VERSION, Store, schema
from teachbot.store.copying import content_digest
from teachbot.store.merging import import_database
from teachbot.teaching import TeachingSession


def finished_session(store, relation, demo_positions, answers):
    demos = [block_scene(f"{relation}-{i}", 1.0 + i) for i in range(len(demo_positions))]
    session = TeachingSession.start(
        store, relation, "bo", demos, 4, descriptors=line_descriptors(demo_positions)
    )
    for yes in answers:
        session.answer(yes)
    session.finish()
    return session


@pytest.fixture
def two_databases(tmp_path, new_db_location):
    """Here (a file or a server database) and there (a file): the same base, and there a
    finished session more."""
    here = new_db_location("here")
    for location in (here, tmp_path / "there.sqlite"):
        make_store(location, np.arange(12.0), ["a"] * 6 + ["b"] * 6)[0].close()
    with Store.open(tmp_path / "there.sqlite", create=False) as there:
        finished_session(there, "stacked", [2.2, 3.1], [True, False, True, False, True])
    return here, tmp_path / "there.sqlite"


def fingerprint(location):
    """A file's bytes, or a server database's content digest."""
    if isinstance(location, Path):
        return location.read_bytes()
    with Store.open(location, create=False) as store:
        return content_digest(store)


def test_import_merges_and_recognises_duplicates(two_databases, capsys):
    here, there = two_databases
    before = there.read_bytes()
    code, out, err = run(capsys, "db", "import", str(there), "--db", str(here), "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["sessions"] == {"imported": 1, "duplicates": 0}
    assert report["scenes"] == {"imported": 2, "duplicates": 12}
    # demo-demo, answers, implied (dataset labels are label groups of the scenes, not rows)
    labels_there = 1 + 2 * 5 + (3 * 2 // 2 + 3 * 2)
    assert report["labels"] == {"imported": labels_there, "duplicates": 0}
    assert there.read_bytes() == before

    with Store.open(here, create=False) as store, Store.open(there, create=False) as other:
        assert len(store.scene_ids()) == 14
        session = TeachingSession.resume(store, store.session_ids()[0])
        original = TeachingSession.resume(other, other.session_ids()[0])
        assert session.state == "finished" and session.relation == "stacked"
        assert [q.answer for q in session.queries] == [q.answer for q in original.queries]
        names = store.scene_names(store.scene_ids())
        Y_here = store.similarity(store.scene_ids())
        Y_there = other.similarity(other.scene_ids())
        assert names == other.scene_names(other.scene_ids())
        np.testing.assert_array_equal(Y_here, Y_there)
        np.testing.assert_array_equal(session.demo_descriptors(), original.demo_descriptors())

    code, out, _ = run(capsys, "db", "import", str(there), "--db", str(here), "--json")
    again = json.loads(out)
    assert again["sessions"] == {"imported": 0, "duplicates": 1}
    assert again["scenes"]["imported"] == 0 and again["labels"]["imported"] == 0
    with Store.open(here, create=False) as store:
        assert len(store.session_ids()) == 1 and len(store.scene_ids()) == 14


def test_import_refuses_bad_files_and_itself(two_databases, tmp_path, capsys):
    here, _ = two_databases
    foreign = tmp_path / "foreign.sqlite"
    with sqlite3.connect(foreign) as connection:
        connection.execute("CREATE TABLE t(x)")
    connection.close()
    before_here, before_foreign = fingerprint(here), foreign.read_bytes()
    code, out, err = run(capsys, "db", "import", str(foreign), "--db", str(here))
    assert code == 2 and out == "" and "not a teachbot database" in err
    assert len(err.strip().splitlines()) == 1
    assert foreign.read_bytes() == before_foreign
    if isinstance(here, Path):
        with Store.open(here, create=False) as store, pytest.raises(InputError, match="itself"):
            import_database(store, here)
    assert fingerprint(here) == before_here


def make_v1(path):
    connection = sqlite3.connect(path, isolation_level=None)
    schema._migrate_to_v1(connection)
    connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    connection.execute("PRAGMA user_version = 1")
    connection.execute("INSERT INTO migrations VALUES (1, 'v1', '2026-01-01T00:00:00+00:00')")
    connection.close()


def test_old_schema_is_migrated(tmp_path):
    path = tmp_path / "v1.sqlite"
    make_v1(path)
    with Store.open(path, create=False) as store:
        assert store.schema_version == SCHEMA_VERSION == 7
        versions = [r[0] for r in store.query("SELECT version FROM migrations ORDER BY version")]
        assert versions == [1, 2, 3, 4, 5, 6, 7]
        columns = [r[1] for r in store.query("PRAGMA table_info(metrics)")]
        assert "training" in columns
        assert "scene_id" in [r[1] for r in store.query("PRAGMA table_info(results)")]
        tables = {r[0] for r in store.query("SELECT name FROM sqlite_master WHERE type='table'")}
        assert {"studies", "study_placements", "demo_sets"} <= tables
        assert "label_group" in [r[1] for r in store.query("PRAGMA table_info(scenes)")]
        assert "search_options" in [r[1] for r in store.query("PRAGMA table_info(results)")]


def test_importing_an_old_schema_leaves_it_unchanged(two_databases, tmp_path):
    here, _ = two_databases
    old = tmp_path / "v1.sqlite"
    make_v1(old)
    before = old.read_bytes()
    with Store.open(here, create=False) as store:
        report = import_database(store, old)
    assert report["sessions"]["imported"] == 0
    assert old.read_bytes() == before


def test_scene_ids_are_kept_and_never_given_again_after_the_v7_migration(tmp_path):
    """A version-6 file with scenes, labels, a session and descriptors: the rebuild keeps
    every id and reference, the foreign keys stay on, and a deleted last id is not reused."""
    path = tmp_path / "old.sqlite"
    store = make_store(path, np.arange(12.0), ["a"] * 6 + ["b"] * 6)[0]
    finished_session(store, "stacked", [2.2, 3.1], [True, False, True, False, True])
    store.close()
    with Store.open(path, create=False) as store:
        (sql,) = store.query("SELECT sql FROM sqlite_master WHERE name = 'scenes'")[0]
        assert "AUTOINCREMENT" in sql
    old = tmp_path / "v6.sqlite"
    _as_version_6(path, old)
    before = _rows(old)
    with Store.open(old, create=False) as store:
        assert store.schema_version == 7
        assert _rows(old, store.connection) == before
        assert store.query("PRAGMA foreign_keys") == [(1,)]
        assert store.query("PRAGMA foreign_key_check") == []
        last = max(store.scene_ids())
        store.execute("DELETE FROM descriptors WHERE scene_id = ?", (last,))
        store.execute("DELETE FROM labels WHERE scene_a = ? OR scene_b = ?", (last, last))
        store.execute("UPDATE sessions SET demos = '[]'")
        store.execute("DELETE FROM queries WHERE scene_id = ?", (last,))
        store.execute("DELETE FROM scenes WHERE id = ?", (last,))
        assert store.add_scene(block_scene("new", 7.0)) == last + 1


def _as_version_6(path, out):
    """A copy of ``path`` whose scenes table has the plain key of schema version 6."""
    import shutil

    shutil.copyfile(path, out)
    connection = sqlite3.connect(out, isolation_level=None)
    try:
        connection.execute("PRAGMA foreign_keys = OFF")
        connection.execute("BEGIN")
        (sql,) = connection.execute(
            "SELECT sql FROM sqlite_master WHERE name = 'scenes'"
        ).fetchone()
        indexes = [
            r[0]
            for r in connection.execute(
                "SELECT sql FROM sqlite_master WHERE type = 'index' AND tbl_name = 'scenes'"
                " AND sql IS NOT NULL"
            )
        ]
        connection.execute(sql.replace("AUTOINCREMENT", "").replace("scenes", "scenes_old", 1))
        connection.execute("INSERT INTO scenes_old SELECT * FROM scenes")
        connection.execute("DROP TABLE scenes")
        connection.execute("ALTER TABLE scenes_old RENAME TO scenes")
        for index in indexes:
            connection.execute(index)
        connection.execute("DELETE FROM migrations WHERE version = 7")
        connection.execute("PRAGMA user_version = 6")
        connection.execute("COMMIT")
        assert (
            "AUTOINCREMENT"
            not in connection.execute(
                "SELECT sql FROM sqlite_master WHERE name = 'scenes'"
            ).fetchone()[0]
        )
    finally:
        connection.close()


def _rows(path, connection=None):
    """Every table's rows but the migration log's, in a fixed order."""
    own = connection is None
    connection = connection or sqlite3.connect(path)
    try:
        tables = [
            r[0]
            for r in connection.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'"
                " AND name NOT LIKE 'sqlite_%' AND name <> 'migrations' ORDER BY name"
            )
        ]
        return {t: sorted(map(repr, connection.execute(f"SELECT * FROM {t}"))) for t in tables}
    finally:
        if own:
            connection.close()
