"""A --db file that is corrupt, foreign or from a newer schema: one clear error, bytes unchanged."""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
from standin import make_store, run_main

from teachbot.errors import InputError
from teachbot.store import APPLICATION_ID, SCHEMA_VERSION, Store


@pytest.fixture(scope="module")
def good_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("good") / "good.sqlite"
    store, _ = make_store(path, np.arange(12.0), ["a"] * 6 + ["b"] * 6)
    store.close()
    return path


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "teachbot", *args], capture_output=True, text=True, timeout=60
    )


def _garbage(path, good_db):
    path.write_bytes(bytes(range(256)) * 64)


def _empty(path, good_db):
    path.write_bytes(b"")


def _foreign(path, good_db):
    with sqlite3.connect(path) as connection:
        connection.execute("CREATE TABLE photos(id INTEGER PRIMARY KEY, data BLOB)")
        connection.execute("INSERT INTO photos(data) VALUES (x'00ff')")
    connection.close()


def _newer(path, good_db):
    shutil.copy(good_db, path)
    connection = sqlite3.connect(path)
    connection.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    connection.close()


def _corrupt(path, good_db):
    data = bytearray(good_db.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    for offset in range(page, len(data) - page, page):  # every page but the first and last
        data[offset : offset + 64] = b"\xa5" * 64
    path.write_bytes(bytes(data))


def _tables_missing(path, good_db):
    connection = sqlite3.connect(path)
    connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    connection.execute("PRAGMA user_version = 1")
    connection.execute("CREATE TABLE scenes(id INTEGER PRIMARY KEY)")
    connection.commit()
    connection.close()


CASES = {
    "garbage": (_garbage, "not an SQLite file"),
    "empty": (_empty, "not an SQLite file"),
    "foreign": (_foreign, "application id 0x0"),
    "newer": (_newer, "newer than this teachbot"),
    "corrupt": (_corrupt, "corrupt"),
    "tables-missing": (_tables_missing, "missing tables"),
}


def check_refused(tmp_path, path, before, code, out, err, message):
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert "nothing was changed" in lines[0]
    assert out == ""
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["given.sqlite"]


@pytest.mark.parametrize("case", ["corrupt", "foreign", "newer"])
def test_bad_db_file_one_error_and_unchanged(tmp_path, good_db, case):
    """Through the installed entry point, in a process of its own."""
    make, message = CASES[case]
    path = tmp_path / "given.sqlite"
    make(path, good_db)
    before = path.read_bytes()
    result = run_cli("sessions", "list", "--db", str(path))
    check_refused(tmp_path, path, before, result.returncode, result.stdout, result.stderr, message)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize(
    "command",
    [
        ["sessions", "list", "--json"],
        ["sessions", "show", "1"],
        ["retrain", "--json"],
        ["db", "import", "/nonexistent.sqlite"],
    ],
)
def test_every_command_refuses_bad_db_files(tmp_path, good_db, case, command, capsys):
    make, message = CASES[case]
    path = tmp_path / "given.sqlite"
    make(path, good_db)
    before = path.read_bytes()
    code, out, err = run_main(capsys, *command, "--db", str(path))
    check_refused(tmp_path, path, before, code, out, err, message)


def test_bad_file_through_the_api(tmp_path, good_db):
    path = tmp_path / "x.sqlite"
    _newer(path, good_db)
    before = path.read_bytes()
    with pytest.raises(InputError, match="newer"):
        Store.open(path)
    assert path.read_bytes() == before


def test_missing_file_without_create(tmp_path):
    with pytest.raises(InputError, match="no database"):
        Store.open(tmp_path / "none.sqlite", create=False)
    assert not (tmp_path / "none.sqlite").exists()


def test_descriptor_cache_follows_the_preset(tmp_path, good_db):
    path = tmp_path / "db.sqlite"
    shutil.copy(good_db, path)
    with Store.open(path, create=False) as store:
        first = store.scene_ids()[:1]
        store.execute("DELETE FROM descriptors WHERE scene_id = ?", first)
        computed = store.descriptors(first, "iros2017")
        assert computed.shape == (1, 39)
        other = store.descriptors(first, "paper-text")  # another preset: computed again
        assert other.shape == (1, 39) and not np.allclose(other, computed)
        stored = store.query(
            "SELECT preset FROM descriptors WHERE scene_id = ? ORDER BY preset", first
        )
        assert stored == [("iros2017",), ("paper-text",)]
        np.testing.assert_array_equal(store.descriptors(first, "iros2017"), computed)


def test_label_precedence(tmp_path, good_db):
    path = tmp_path / "db.sqlite"
    shutil.copy(good_db, path)
    with Store.open(path, create=False) as store:
        a, b, c = store.scene_ids()[:3]
        assert store.similarity([a, b])[0, 1] == 1  # dataset: same relation
        store.add_label(a, b, 0, "implied")
        assert store.similarity([a, b])[0, 1] == 1  # an implication does not beat the dataset
        store.add_label(b, a, 0, "teacher")
        assert store.similarity([a, b])[0, 1] == 0  # the teacher does
        Y = store.similarity([c, a])
        assert Y[0, 1] == Y[1, 0] == 1 and Y[0, 0] == 1
