"""`teachbot db import` checks every row of the other database before writing anything."""

from __future__ import annotations

import io
import os
import pickle
import shutil
import sqlite3
import tempfile

import numpy as np
import pytest
from standin import make_store
from standin import run_main as run
from test_import_and_migrations import finished_session

from teachbot.store import Store
from teachbot.store.merging import COPY_PREFIX

TABLES = ("sessions", "scenes", "descriptors", "labels", "metrics", "queries", "results")


@pytest.fixture
def here_and_there(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    here, _ = make_store(tmp_path / "here.sqlite", np.arange(12.0), ["a"] * 6 + ["b"] * 6)
    here.close()
    shutil.copy(tmp_path / "here.sqlite", tmp_path / "there.sqlite")
    with Store.open(tmp_path / "there.sqlite", create=False) as there:
        finished_session(there, "stacked", [2.2, 3.1], [True, False, True, False, True])
        there.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    return tmp_path / "here.sqlite", tmp_path / "there.sqlite"


def counts(path):
    with Store.open(path, create=False) as store:
        return {table: store.count(table) for table in TABLES}


def edit(path, *statements, parameters=()):
    connection = sqlite3.connect(path, isolation_level=None)
    connection.execute("PRAGMA foreign_keys = OFF")
    for i, statement in enumerate(statements):
        connection.execute(statement, parameters if i == len(statements) - 1 else ())
    connection.close()


def demo_scene_id(path):
    connection = sqlite3.connect(path)
    (scene_id,) = connection.execute(
        "SELECT id FROM scenes WHERE session_id IS NOT NULL ORDER BY id LIMIT 1"
    ).fetchone()
    connection.close()
    return scene_id


def without_constraints(table):
    return (
        f"CREATE TABLE loose AS SELECT * FROM {table}",
        f"DROP TABLE {table}",
        f"ALTER TABLE loose RENAME TO {table}",
    )


def _nested_header_blob():
    raw = b'{"format": "teachbot-metric", "version": 1, "kind": "lmnn", "params": ' + b"[" * 50_000
    buffer = io.BytesIO()
    np.savez(buffer, header=np.frombuffer(raw, np.uint8))
    return buffer.getvalue()


CASES = {
    "descriptor of the wrong length": (
        lambda p: edit(
            p,
            "UPDATE descriptors SET vector = ? WHERE scene_id = ?",
            parameters=(np.zeros(5).tobytes(), demo_scene_id(p)),
        ),
        "descriptors row",
    ),
    "descriptor with NaN": (
        lambda p: edit(
            p,
            "UPDATE descriptors SET vector = ? WHERE scene_id = ?",
            parameters=(np.array([np.nan, 0, 0]).tobytes(), demo_scene_id(p)),
        ),
        "NaN",
    ),
    "descriptor with Inf": (
        lambda p: edit(
            p,
            "UPDATE descriptors SET vector = ? WHERE scene_id = ?",
            parameters=(np.array([np.inf, 0, 0]).tobytes(), demo_scene_id(p)),
        ),
        "NaN or infinite",
    ),
    "garbage scene JSON": (
        lambda p: edit(
            p,
            "UPDATE scenes SET scene_json = '{{{garbage' WHERE id = ?",
            parameters=(demo_scene_id(p),),
        ),
        "not JSON",
    ),
    "scene JSON with NaN": (
        lambda p: edit(
            p,
            "UPDATE scenes SET scene_json = replace(scene_json,"
            " '\"translation\": [0.0, 0.0, 0.0]', "
            "'\"translation\": [NaN, 0.0, 0.0]')  WHERE id = ?",
            parameters=(demo_scene_id(p),),
        ),
        "scene JSON",
    ),
    "scene 1e308 away": (
        lambda p: edit(
            p,
            "UPDATE scenes SET scene_json = replace(scene_json,"
            " '\"translation\": [0.0, 0.0, 0.0]', "
            "'\"translation\": [1e308, 0.0, 0.0]')  WHERE id = ?",
            parameters=(demo_scene_id(p),),
        ),
        "within 100 m",
    ),
    "/etc/passwd as a mesh": (
        lambda p: edit(p, "UPDATE objects SET spec = '/etc/passwd'"),
        "/etc/passwd",
    ),
    "a raw pickle as a metric": (
        lambda p: edit(p, "UPDATE metrics SET blob = ?", parameters=(pickle.dumps({"L": 1}),)),
        "metrics row",
    ),
    "a deeply nested metric header": (
        lambda p: edit(p, "UPDATE metrics SET blob = ?", parameters=(_nested_header_blob(),)),
        "metrics row",
    ),
    "duplicate session uid": (
        lambda p: edit(
            p,
            *without_constraints("sessions"),
            "INSERT INTO sessions SELECT id + 100, uid, relation, teacher, 'finished', started,"
            " ended, neighbours, preset, leaf, eps_nn, decision, prior_metric_id,"
            " local_metric_id, '[]' FROM sessions",
        ),
        "appears 2 times",
    ),
    "finished session without demos": (
        lambda p: edit(p, "UPDATE sessions SET demos = '[]'"),
        "without demos",
    ),
    "label naming no scene": (
        lambda p: edit(
            p, "UPDATE labels SET scene_b = 99999 WHERE id = (SELECT MAX(id) FROM labels)"
        ),
        "labels row",
    ),
    "query naming no scene": (
        lambda p: edit(p, "UPDATE queries SET scene_id = 99999 WHERE position = 0"),
        "queries row",
    ),
    "scene naming no object": (
        lambda p: edit(
            p, "UPDATE scenes SET object_id = 999 WHERE id = ?", parameters=(demo_scene_id(p),)
        ),
        "names no object",
    ),
    "duplicate scene id": (
        lambda p: edit(
            p,
            *without_constraints("scenes"),
            "INSERT INTO scenes SELECT * FROM scenes WHERE id = 1",
        ),
        "appears 2 times",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_one_bad_row_refuses_the_whole_import(here_and_there, capsys, case, monkeypatch):
    import teachbot.store.database as database
    from teachbot.metrics import load_metric

    if "metric" in case:  # the real loader's checks, as a real import runs them
        monkeypatch.setattr(database, "_load_metric", load_metric)
    here, there = here_and_there
    make, message = CASES[case]
    make(there)
    before_here, before_there = counts(here), there.read_bytes()
    code, _out, err = run(capsys, "db", "import", str(there), "--db", str(here))
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith(f"error: {there}: "), lines
    assert message in lines[0] and "nothing was imported" in lines[0], lines
    assert COPY_PREFIX not in lines[0] and "import.sqlite" not in lines[0]
    assert counts(here) == before_here
    assert there.read_bytes() == before_there
    assert os.listdir(tempfile.gettempdir()) == []


def test_a_good_import_still_works_and_leaves_no_copy(here_and_there, capsys):
    here, there = here_and_there
    code, _, err = run(capsys, "db", "import", str(there), "--db", str(here))
    assert code == 0, err
    assert counts(here)["sessions"] == 1
    assert os.listdir(tempfile.gettempdir()) == []


def test_a_file_with_a_write_ahead_log(here_and_there, capsys):
    here, there = here_and_there
    keep = Store.open(there, create=False)  # holds the log open: its content is not folded in
    try:
        keep.execute("PRAGMA wal_autocheckpoint = 0")
        keep.execute("UPDATE sessions SET teacher = 'from the log'")
        assert os.path.getsize(str(there) + "-wal") > 0
        code, _, err = run(capsys, "db", "import", str(there), "--db", str(here))
    finally:
        keep.close()
    assert code == 0, err
    with Store.open(here, create=False) as store:
        assert store.query("SELECT teacher FROM sessions") == [("from the log",)]
    assert os.listdir(tempfile.gettempdir()) == []


def test_copies_left_by_a_killed_import_are_removed(here_and_there, capsys):
    here, there = here_and_there
    dead = os.fork()
    if dead == 0:
        os._exit(0)
    os.waitpid(dead, 0)
    stale = os.path.join(tempfile.gettempdir(), f"{COPY_PREFIX}{dead}-abc")
    os.mkdir(stale)
    open(os.path.join(stale, "import.sqlite"), "wb").close()
    code, _, err = run(capsys, "db", "import", str(there), "--db", str(here))
    assert code == 0, err
    assert not os.path.exists(stale)
