"""A PostgreSQL server as the shared knowledge base, and what both back ends share.

Moving a file onto a server and back (`db import` into an empty database, `db export`),
names with SQL in them, refusing another application's or a newer database untouched,
the first use of an empty server, two retrains at once, and no password in any output.
"""

from __future__ import annotations

import json
from urllib.parse import urlsplit, urlunsplit

import numpy as np
import pytest
from standin import block_scene, line_descriptors, make_store, run_main
from test_default_database import two_builders_at_once

from teachbot.errors import InputError
from teachbot.store import SCHEMA_VERSION, Store, server
from teachbot.store.copying import content_digest
from teachbot.store.dialect import translate
from teachbot.store.location import ServerLocation, mask_url, parse_location
from teachbot.store.retraining import retrain
from teachbot.teaching import TeachingSession
from tests.conftest import PG_ENV

CRAFTED = [
    "x'); DROP TABLE labels; --",
    'Robert"); DELETE FROM sessions WHERE ("1" = "1',
    "100% ?; %s %(name)s $1 \\x00ff",
    "ünïcødé — 名前 '' \"\"",
]


def cli(capsys, *args):
    code, out, err = run_main(capsys, *args)
    assert code == 0, err
    return json.loads(out) if "--json" in args else out


def teach_some(store, relation="stacked", teacher="bo", answers=(True, False, True), finish=True):
    session = TeachingSession.start(
        store, relation, teacher, [block_scene(f"{relation}-demo", 1.0)], 4,
        descriptors=line_descriptors([2.2]),
    )  # fmt: skip
    for yes in answers:
        session.answer(yes)
    if finish:
        for _ in range(len(session.queries) - len(answers)):
            session.answer(False)
        session.finish()
    return session


# ---------------------------------------------------------------- moving between back ends


def test_import_into_a_new_database_copies_and_export_gives_it_back(
    tmp_path, new_db_location, capsys
):
    source = tmp_path / "robot.sqlite"
    store, _ = make_store(source, np.arange(12.0), ["a"] * 6 + ["b"] * 6)
    with store:
        teach_some(store)
        unfinished = teach_some(store, "inside", "cy", answers=(True,), finish=False).id
        digest = content_digest(store)
    before = source.read_bytes()

    target = new_db_location("lab")
    report = cli(capsys, "db", "import", str(source), "--db", str(target), "--json")
    assert report["copied"] is True and report["rows"]["scenes"] == 14
    assert report["sessions"] == {"imported": 2, "duplicates": 0}
    assert source.read_bytes() == before
    assert cli(capsys, "db", "digest", "--db", str(target), "--json")["sha256"] == digest["sha256"]

    with Store.open(target, create=False) as lab:  # the prior is the prior, sessions resume
        assert lab.prior_metric_id() == 1
        session = TeachingSession.resume(lab, unfinished)
        assert session.current.index == 1
        session.answer(True)
        new_scene = lab.add_scene(block_scene("after the copy", 3.0))
        assert new_scene == 15  # ids continue after the copied ones
    listing = cli(capsys, "sessions", "list", "--json", "--db", str(target))
    assert [(row["teacher"], row["answered"]) for row in listing] == [("bo", 4), ("cy", 2)]

    out = tmp_path / "back.sqlite"
    exported = cli(capsys, "db", "export", str(out), "--db", str(target), "--json")
    assert exported["rows"]["scenes"] == 15
    with Store.open(target, create=False) as lab, Store.open(out, create=False) as back:
        assert content_digest(back) == content_digest(lab)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no leftovers

    code, _, err = run_main(capsys, "db", "export", str(out), "--db", str(target))
    assert code == 2 and "already exists" in err  # never overwritten
    code, _, err = run_main(capsys, "db", "import", str(source), "--db", str(target), "--json")
    assert code == 0  # into an existing knowledge base: a merge that finds it all there


def test_merge_into_a_server_database(tmp_path, new_db_location, capsys):
    here = new_db_location("here")
    make_store(here, np.arange(12.0), ["a"] * 6 + ["b"] * 6)[0].close()
    there = tmp_path / "there.sqlite"
    store, _ = make_store(there, np.arange(12.0), ["a"] * 6 + ["b"] * 6)
    with store:
        teach_some(store)
    report = cli(capsys, "db", "import", str(there), "--db", str(here), "--json")
    assert report["sessions"] == {"imported": 1, "duplicates": 0}
    assert report["scenes"] == {"imported": 1, "duplicates": 12}
    again = cli(capsys, "db", "import", str(there), "--db", str(here), "--json")
    assert again["sessions"] == {"imported": 0, "duplicates": 1}


# ---------------------------------------------------------------- text from people


@pytest.mark.parametrize("name", CRAFTED)
def test_sql_in_names_round_trips_as_text(db_location, name, capsys):
    store, _ = make_store(db_location, np.arange(12.0), ["a"] * 6 + ["b"] * 6)
    with store:
        session = teach_some(store, relation=name, teacher=name)
        scene_id = store.add_scene(block_scene(name, 2.0), relation=name, source=name)
        assert store.scene(scene_id).name == name and store.scene(scene_id).relation == name
        assert TeachingSession.resume(store, session.id).teacher == name
        assert store.count("labels") > 0 and store.count("sessions") == 1
    listing = cli(capsys, "sessions", "list", "--json", "--db", str(db_location))
    assert [(row["relation"], row["teacher"]) for row in listing] == [(name, name)]
    shown = cli(capsys, "sessions", "show", str(session.id), "--json", "--db", str(db_location))
    assert shown["relation"] == name and shown["demos"][0]["name"] == f"{name}-demo"


def test_dialect_translation():
    assert translate("SELECT a FROM t WHERE b = ? AND c LIKE '%?%'") == (
        "SELECT a FROM t WHERE b = %s AND c LIKE '%%?%%'"
    )
    assert translate("SELECT '%' FROM t", parameters=False) == "SELECT '%' FROM t"
    assert translate("DELETE FROM t WHERE s IS ?") == (
        "DELETE FROM t WHERE s IS NOT DISTINCT FROM %s"
    )
    assert translate("INSERT OR IGNORE INTO d(a) VALUES (?)") == (
        "INSERT INTO d(a) VALUES (%s) ON CONFLICT DO NOTHING"
    )
    ddl = translate("-- note\nCREATE TABLE m (id INTEGER PRIMARY KEY, blob BLOB, x REAL)")
    assert ddl.endswith(
        "(id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY, blob BYTEA, x DOUBLE PRECISION)"
    )


# ---------------------------------------------------------------- credentials


def test_urls_print_without_passwords():
    url = "postgresql://robot:s3cret@lab:5432/kb?password=s3cret&sslmode=require"
    assert mask_url(url) == "postgresql://robot@lab:5432/kb?sslmode=require"
    location = parse_location(url)
    assert isinstance(location, ServerLocation) and "s3cret" not in f"{location} {location!r}"
    assert location.url == url
    with pytest.raises(InputError, match="names no database"):
        parse_location("postgresql://robot:s3cret@lab")


def test_no_password_in_outputs_or_the_database(new_server_location, tmp_path, capsys):
    location = new_server_location("secret")
    # the test server trusts local logins, so the password is accepted and ignored
    parts = urlsplit(location.url)
    if not parts.hostname or not parts.port:
        pytest.skip(f"{PG_ENV} is not of the form postgresql://USER@HOST:PORT/DB")
    netloc = f"{parts.username or 'postgres'}:s3cret-pw@{parts.hostname}:{parts.port}"
    with_password = urlunsplit(parts._replace(netloc=netloc))
    make_store(with_password, np.arange(12.0), ["a"] * 6 + ["b"] * 6)[0].close()
    outputs = []
    for args in (
        ("sessions", "list", "--json"),
        ("retrain", "--json"),
        ("db", "export", str(tmp_path / "copy.sqlite"), "--json"),
        ("db", "digest"),
    ):
        code, out, err = run_main(capsys, *args, "--db", with_password)
        assert code == 0, err
        outputs.append(out + err)
    wrong_port = with_password.replace(f":{parts.port}/", ":1/")
    code, out, err = run_main(capsys, "sessions", "list", "--db", wrong_port)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "cannot connect" in err
    outputs.append(out + err)
    assert not [o for o in outputs if "s3cret-pw" in o]
    assert b"s3cret-pw" not in (tmp_path / "copy.sqlite").read_bytes()


# ---------------------------------------------------------------- retraining


def test_two_retrains_at_once_make_one_new_prior(db_location):
    store, _ = make_store(db_location, np.arange(12.0), ["a"] * 6 + ["b"] * 6)
    with store, Store.open(db_location, create=False) as other:
        with store.exclusive("retrain"):  # a retrain is running (in another process)
            with pytest.raises(InputError, match="another retrain is running"):
                retrain(other, "lmnn")
        assert len(other.prior_history()) == 1
        # once the first is done, the next one runs (forced: the stand-in scores the same)
        retrain(other, "lmnn", force=True)
        assert len(store.prior_history()) == 2


# ---------------------------------------------------------------- the server's own checks


@pytest.fixture
def server_location(new_server_location):
    """(A file's checks: test_database_files.py.)"""
    return new_server_location("server")


def raw_connection(location):
    import psycopg

    return psycopg.connect(location.url, autocommit=True)


@pytest.mark.parametrize("command", [("sessions", "list"), ("retrain",), ("db", "digest")])
def test_another_applications_database_is_refused_untouched(server_location, command, capsys):
    with raw_connection(server_location) as connection:
        connection.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
        connection.execute("INSERT INTO customers VALUES (1, 'x')")
    code, out, err = run_main(capsys, *command, "--db", str(server_location))
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "is not a teachbot database (tables of another application: customers)" in err
    with raw_connection(server_location) as connection:
        tables = connection.execute(
            "SELECT table_name FROM information_schema.tables WHERE table_schema = 'public'"
        ).fetchall()
        assert tables == [("customers",)]


def test_a_newer_schema_is_refused_with_one_line(server_location, capsys):
    make_store(server_location, [0.0, 1.0], ["a", "b"])[0].close()
    with raw_connection(server_location) as connection:
        connection.execute(f"UPDATE teachbot_header SET user_version = {SCHEMA_VERSION + 1}")
    with pytest.raises(InputError, match="upgrade teachbot; nothing was changed"):
        Store.open(server_location)
    code, _, err = run_main(capsys, "sessions", "list", "--db", str(server_location))
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert f"schema version {SCHEMA_VERSION + 1}, newer than this teachbot" in err
    with raw_connection(server_location) as connection:
        assert connection.execute("SELECT user_version FROM teachbot_header").fetchone() == (
            SCHEMA_VERSION + 1,
        )
        assert connection.execute("SELECT COUNT(*) FROM migrations").fetchone() == (SCHEMA_VERSION,)


def test_first_use_of_an_empty_server_builds_the_default(server_location, monkeypatch):
    built = []

    def builder(path, progress):
        built.append(path)
        make_store(path, [0.0, 1.0, 2.0], ["a", "a", "b"])[0].close()

    monkeypatch.setattr(server, "default_builder", builder)
    with pytest.raises(InputError, match="no teachbot database"):
        Store.open(server_location, create=False)
    messages = []
    with Store.open(server_location, progress=messages.append) as store:
        assert len(store.scene_ids()) == 3 and store.prior_metric_id() == 1
        assert store.schema_version == SCHEMA_VERSION
    with Store.open(server_location) as store:
        assert len(store.scene_ids()) == 3
    assert len(built) == 1 and any("first use" in m for m in messages)


def test_a_failed_first_use_leaves_the_server_empty(server_location, monkeypatch):
    def crashing(path, progress):
        make_store(path, [0.0, 1.0], ["a", "b"])[0].close()
        raise RuntimeError("power cut")

    monkeypatch.setattr(server, "default_builder", crashing)
    with pytest.raises(RuntimeError, match="power cut"):
        Store.open(server_location)
    assert not server_location.exists()


def test_two_robots_starting_at_once_build_once(server_location, tmp_path):
    assert two_builders_at_once(server_location, tmp_path / "builds.log") == 1
    with Store.open(server_location, create=False) as store:
        assert len(store.scene_ids()) == 3


def test_an_old_server_schema_is_migrated(server_location):
    connection = server.connect(server_location)
    try:  # a version-1 knowledge base, as an older teachbot made it
        connection.execute("BEGIN IMMEDIATE")
        server._apply(connection, 1)
        connection.execute("COMMIT")
    finally:
        connection.close()
    with Store.open(server_location, create=False) as store:
        assert store.schema_version == SCHEMA_VERSION == 7
        versions = store.query("SELECT version FROM migrations ORDER BY version")
        assert versions == [(1,), (2,), (3,), (4,), (5,), (6,), (7,)]
        assert store.query("SELECT COUNT(*) FROM demo_sets") == [(0,)]
        columns = store.query(
            "SELECT column_name FROM information_schema.columns"
            " WHERE table_schema = current_schema() AND table_name = 'metrics'"
        )
        assert ("training",) in columns
        columns = store.query(
            "SELECT column_name FROM information_schema.columns"
            " WHERE table_schema = current_schema() AND table_name = 'results'"
        )
        assert ("scene_id",) in columns  # issue 16: scored placements as scenes
        assert ("search_options",) in columns
