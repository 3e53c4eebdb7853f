"""--db paths that are no database file, or cannot be written: one line, exit 2, nothing touched."""

from __future__ import annotations

import os
import shlex
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from standin import make_store, run_main

from teachbot.store import APPLICATION_ID

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def good_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("good") / "good.sqlite"
    store, _ = make_store(path, np.arange(12.0), ["a"] * 6 + ["b"] * 6)
    store.close()
    return path


def one_line(code, err, message):
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines


def run_cli(*args, timeout=60, env=None):
    return subprocess.run(
        [sys.executable, "-m", "teachbot", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
    )


@pytest.mark.parametrize("via", ["--db", "TEACHBOT_DB"])
def test_a_fifo_is_refused_not_waited_on(tmp_path, via):
    fifo = tmp_path / "db.sqlite"
    os.mkfifo(fifo)
    if via == "--db":
        result = run_cli("sessions", "list", "--db", str(fifo), timeout=30)
    else:
        result = run_cli("sessions", "list", timeout=30, env={"TEACHBOT_DB": str(fifo)})
    one_line(result.returncode, result.stderr, "named pipe (FIFO), not a database file")


def test_db_under_a_regular_file(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    code, _out, err = run_main(capsys, "sessions", "list", "--db", str(tmp_path / "file" / "db"))
    one_line(code, err, "is a file, not a folder")
    assert (tmp_path / "file").read_text() == "x"


def _wrong_columns(path: Path, good_db: Path) -> None:
    """The right header and table names, one table with other columns."""
    shutil.copy(good_db, path)
    connection = sqlite3.connect(path, isolation_level=None)
    connection.execute("PRAGMA journal_mode = DELETE")
    connection.execute("DROP TABLE answer_log")
    connection.execute("CREATE TABLE answer_log(id INTEGER PRIMARY KEY, what TEXT)")
    connection.close()


@pytest.mark.parametrize("command", [["sessions", "list"], ["retrain", "--json"]])
def test_wrong_columns_found_before_any_write(tmp_path, good_db, capsys, command):
    path = tmp_path / "given.sqlite"
    _wrong_columns(path, good_db)
    before = path.read_bytes()
    assert before[18:20] == b"\x01\x01"  # rollback journal, not WAL
    code, _out, err = run_main(capsys, *command, "--db", str(path))
    one_line(code, err, "table answer_log lacks columns session_id, position")
    assert "nothing was changed" in err
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["given.sqlite"]


def _read_only_run(folder: Path, db: Path, args: list[str], file_writable: bool):
    """Run teachbot with ``folder`` read-only (a read-only mount for root, chmod otherwise)."""
    command = [sys.executable, "-m", "teachbot", *args]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if os.geteuid() != 0:
        os.chmod(folder, 0o555)
        if not file_writable:
            os.chmod(db, 0o444)
        try:
            return subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)
        finally:
            os.chmod(folder, 0o755)
            os.chmod(db, 0o644)
    if shutil.which("unshare") is None:
        pytest.skip("needs unshare to make a read-only mount as root")
    script = f"mount --bind {shlex.quote(str(folder))} {shlex.quote(str(folder))}"
    script += f" && mount -o remount,bind,ro {shlex.quote(str(folder))}"
    if file_writable:
        script += f" && mount --bind {shlex.quote(str(db))} {shlex.quote(str(db))}"
        script += f" && mount -o remount,bind,rw {shlex.quote(str(db))}"
    script += " && exec " + shlex.join(command)
    result = subprocess.run(
        ["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=120, env=env
    )
    if "mount:" in result.stderr or "unshare:" in result.stderr:
        pytest.skip(f"cannot make a read-only mount here: {result.stderr.strip()}")
    return result


def test_read_only_database_refused_before_retraining(tmp_path, good_db):
    folder = tmp_path / "ro"
    folder.mkdir()
    db = folder / "db.sqlite"
    shutil.copy(good_db, db)
    before = db.read_bytes()
    result = _read_only_run(folder, db, ["retrain", "--db", str(db)], file_writable=False)
    one_line(result.returncode, result.stderr, "is read-only")
    assert "fitting" not in result.stderr.lower()
    assert db.read_bytes() == before


def test_database_in_a_read_only_folder(tmp_path, good_db):
    folder = tmp_path / "ro"
    folder.mkdir()
    db = folder / "db.sqlite"
    shutil.copy(good_db, db)
    result = _read_only_run(folder, db, ["sessions", "list", "--db", str(db)], file_writable=True)
    one_line(result.returncode, result.stderr, "is read-only: SQLite needs to write its journal")
    assert "corrupt" not in result.stderr


def test_application_id_constant_is_what_files_carry(good_db):
    # The wrong-columns file above is only a fair test if its header passes the first check.
    assert int.from_bytes(good_db.read_bytes()[68:72], "big") == APPLICATION_ID
