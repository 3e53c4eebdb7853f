"""Checks on a database *file* that run before SQLite opens it or anything is written.

Only the SQLite store uses these: they are about paths, file types, permissions and the
columns of an SQLite file.  Each raises `InputError` with one line that says what is wrong
and that nothing was changed.

* `check_database_path`: the path is a regular file (a FIFO would block every command
  forever, a device or socket is no database) or does not exist yet, and no component of
  its folder is a regular file.
* `check_writable`: the file and its folder can be written (SQLite's write-ahead log needs
  ``-wal`` / ``-shm`` files beside it), so that a command that works for minutes before
  its first write (``teachbot retrain``) fails at once instead.
* `check_columns`: every table has the columns of the schema version in the file header,
  read from SQLite's catalogue before the journal mode is switched or a migration runs.
"""

from __future__ import annotations

import os
import sqlite3
import stat
from functools import cache
from pathlib import Path

from teachbot.errors import InputError

NOTHING_CHANGED = "nothing was changed"


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISFIFO, "a named pipe (FIFO)"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISDIR, "a folder"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def check_database_path(path: Path) -> bool:
    """Refuse a path that cannot hold a database file; say whether the file exists.

    Parameters
    ----------
    path : Path
        The ``--db`` (or ``$TEACHBOT_DB``) path.

    Returns
    -------
    bool
        ``True`` if a regular file is there, ``False`` if nothing is (yet).

    Raises
    ------
    InputError
        The path is a folder, FIFO, socket or device, or one of its folders is a file.
    """
    try:
        mode = os.stat(path).st_mode  # follows symlinks: what SQLite would open
    except FileNotFoundError:
        mode = None
    except NotADirectoryError:
        mode = None
    except OSError as exc:
        raise InputError(f"cannot use database {path}: {exc.strerror or exc}") from None
    if mode is not None:
        if not stat.S_ISREG(mode):
            raise InputError(f"{path} is {_kind(mode)}, not a database file; {NOTHING_CHANGED}")
        return True
    for parent in Path(path).absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"cannot create database {path}: {parent} is a file, not a folder")
            break
    return False


def check_writable(path: Path) -> None:
    """Refuse a database file or folder that this process cannot write.

    Raises
    ------
    InputError
        The file is read-only, or its folder is (no room for the write-ahead log).
    """
    folder = Path(path).absolute().parent
    if not os.access(path, os.W_OK):
        raise InputError(
            f"{path} is read-only: teachbot writes every answer to it "
            f"(make it writable, or copy it); {NOTHING_CHANGED}"
        )
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(
            f"the folder {folder} of database {path} is read-only: SQLite needs to write its "
            f"journal files beside the database; {NOTHING_CHANGED}"
        )


def check_creatable(path: Path) -> None:
    """Refuse to build a new database where none can be written.

    Raises
    ------
    InputError
        The nearest existing folder of ``path`` cannot be written.
    """
    for parent in Path(path).absolute().parents:
        if parent.exists():
            if not os.access(parent, os.W_OK | os.X_OK):
                raise InputError(f"cannot create database {path}: {parent} is read-only")
            return


@cache
def _expected_columns(version: int) -> dict[str, tuple[str, ...]]:
    from teachbot.store import schema

    memory = sqlite3.connect(":memory:", isolation_level=None)
    try:
        for step in range(1, version + 1):
            schema.MIGRATIONS[step][1](memory)
        return _columns(memory)
    finally:
        memory.close()


def _columns(connection: sqlite3.Connection) -> dict[str, tuple[str, ...]]:
    tables = [
        row[0]
        for row in connection.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%'"
        )
    ]
    return {
        table: tuple(row[1] for row in connection.execute(f'PRAGMA table_info("{table}")'))
        for table in tables
    }


def check_columns(connection: sqlite3.Connection, path: Path) -> None:
    """Refuse a file whose tables lack a column of the schema its header claims.

    Extra columns are tolerated (they harm no query); missing ones would fail later, after
    the file was already switched to write-ahead logging.

    Raises
    ------
    InputError
        A table misses a column, naming the table and the columns.
    """
    version = connection.execute("PRAGMA user_version").fetchone()[0]
    expected = _expected_columns(version)
    found = _columns(connection)
    for table, columns in expected.items():
        missing = [c for c in columns if c not in found.get(table, ())]
        if missing:
            raise InputError(
                f"{path} is not a teachbot database (table {table} lacks columns "
                f"{', '.join(missing)}); {NOTHING_CHANGED}"
            )
