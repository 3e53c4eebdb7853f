"""The PostgreSQL back end: connecting, the schema header, checks, migrations, first use.

A knowledge base on a server lives in the *current schema* of the URL's database
(``public`` unless the URL sets ``options=-csearch_path=NAME``).  PostgreSQL has no file
header, so the header fields a file keeps in ``PRAGMA application_id`` / ``user_version``
live in a one-row table `HEADER_TABLE`; the tables, the migrations (`schema.MIGRATIONS`,
the same functions as for a file, through `teachbot.store.dialect`) and the version check
are the same as for a file.

What a database holds decides what happens, before anything is written:

* no tables at all — empty: the first use builds the default knowledge base (under an
  advisory lock, in one transaction, so two robots starting at once build it once and a
  killed build leaves the database empty);
* tables but no teachbot header, another application id, a newer schema or missing
  tables — refused untouched with one line (`InputError`).

Passwords come from libpq's usual places (the URL, ``PGPASSWORD``, ``~/.pgpass``); the
store only ever shows the masked URL (`ServerLocation`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from teachbot.errors import InputError
from teachbot.store import schema
from teachbot.store.dialect import ServerConnection
from teachbot.store.location import ServerLocation
from teachbot.store.schema import APPLICATION_ID, SCHEMA_VERSION, now

HEADER_TABLE = "teachbot_header"
LOCK_TIMEOUT = "30s"  # as the file's busy timeout: a writer waits this long for its turn
CONNECT_TIMEOUT_S = 10

Progress = Callable[[str], None] | None

# ``builder(path, progress)`` writes the default database to an SQLite file; the first use
# of an empty server copies it in (`building.build_default_on_server`; ``None``: it uses
# `building.build_default_database`).  A module-level hook so tests can stand in a small one.
default_builder: Callable[[Path, Progress], None] | None = None


def _driver():
    try:
        import psycopg
    except ImportError:
        raise InputError(
            "a PostgreSQL --db needs psycopg: pip install 'teachbot[postgresql]'"
        ) from None
    return psycopg


def lock_key(connection: Any, purpose: str) -> int:
    """A 64-bit advisory lock key for ``purpose`` in this database and schema."""
    database, current = connection.execute("SELECT current_database(), current_schema()").fetchone()
    digest = hashlib.sha256(f"teachbot:{purpose}:{database}:{current}".encode()).digest()
    return int.from_bytes(digest[:8], "big", signed=True)


def connect(location: ServerLocation) -> ServerConnection:
    """An autocommit connection to the server, as a `ServerConnection`.

    Raises
    ------
    InputError
        The server cannot be reached, refuses the login, or the URL's schema is missing.
    """
    psycopg = _driver()
    try:
        raw = psycopg.connect(
            location.url,
            autocommit=True,
            connect_timeout=CONNECT_TIMEOUT_S,
            application_name="teachbot",
        )
    except psycopg.Error as exc:
        reason = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
        raise InputError(f"cannot connect to {location}: {reason or type(exc).__name__}") from None
    except Exception as exc:  # a malformed URL
        raise InputError(f"cannot connect to {location}: {type(exc).__name__}") from None
    try:
        raw.execute(f"SET lock_timeout = '{LOCK_TIMEOUT}'")
        if raw.execute("SELECT current_schema()").fetchone()[0] is None:
            raise InputError(f"{location}: the schema on the search path does not exist")
        return ServerConnection(raw, lock_key(raw, "write"))
    except BaseException:
        raw.close()
        raise


def tables(connection: ServerConnection) -> set[str]:
    """The tables of the current schema."""
    rows = connection.execute(
        "SELECT table_name FROM information_schema.tables"
        " WHERE table_schema = current_schema() AND table_type = 'BASE TABLE'"
    ).fetchall()
    return {row[0] for row in rows}


def header_version(connection: ServerConnection) -> int:
    """The schema version in the header (0 when there is no header yet)."""
    if HEADER_TABLE not in tables(connection):
        return 0
    return connection.execute(f"SELECT user_version FROM {HEADER_TABLE}").fetchone()[0]


def _not_teachbot(location: ServerLocation, why: str) -> InputError:
    return InputError(f"{location} is not a teachbot database ({why}); nothing was changed")


def inspect(connection: ServerConnection, location: ServerLocation) -> str:
    """``"empty"`` or ``"teachbot"``; anything else is refused (`InputError`), untouched."""
    present = tables(connection)
    if not present:
        return "empty"
    if HEADER_TABLE not in present:
        shown = ", ".join(sorted(present)[:5]) + (", …" if len(present) > 5 else "")
        raise _not_teachbot(location, f"tables of another application: {shown}")
    rows = connection.execute(f"SELECT application_id, user_version FROM {HEADER_TABLE}").fetchall()
    if len(rows) != 1:
        raise _not_teachbot(location, f"{len(rows)} header rows")
    application_id, user_version = rows[0]
    if application_id != APPLICATION_ID:
        raise _not_teachbot(location, f"application id {application_id:#x}")
    schema._check_version(location, user_version)
    missing = schema.EXPECTED_TABLES - present
    if missing:
        raise _not_teachbot(location, f"missing tables: {', '.join(sorted(missing))}")
    return "teachbot"


def holds_knowledge_base(location: ServerLocation) -> bool:
    """Whether the database holds a teachbot knowledge base (refuses a foreign one)."""
    connection = connect(location)
    try:
        return inspect(connection, location) == "teachbot"
    finally:
        connection.close()


def _apply(connection: ServerConnection, version: int) -> None:
    """One migration and its bookkeeping, inside the caller's transaction."""
    description, step = schema.MIGRATIONS[version]
    if version == 1:
        connection.execute(
            f"CREATE TABLE {HEADER_TABLE} (application_id INTEGER NOT NULL,"
            " user_version INTEGER NOT NULL)"
        )
        connection.execute(
            f"INSERT INTO {HEADER_TABLE}(application_id, user_version) VALUES (?, 0)",
            (APPLICATION_ID,),
        )
    step(connection)
    connection.execute(
        "INSERT INTO migrations(version, description, applied_at) VALUES (?, ?, ?)",
        (version, description, now()),
    )
    connection.execute(f"UPDATE {HEADER_TABLE} SET user_version = ?", (version,))


def create_schema(connection: ServerConnection) -> None:
    """Every migration from nothing, inside the caller's (locked) transaction."""
    for version in range(1, SCHEMA_VERSION + 1):
        _apply(connection, version)


def migrate(connection: ServerConnection) -> int:
    """Bring the schema up to `SCHEMA_VERSION`, one migration per transaction.

    Each step re-reads the version under the write lock, so two clients upgrading at once
    apply each migration once.  Returns the version the database had before.
    """
    before = header_version(connection)
    for version in range(before + 1, SCHEMA_VERSION + 1):
        connection.execute("BEGIN IMMEDIATE")
        try:
            if header_version(connection) < version:
                _apply(connection, version)
            connection.execute("COMMIT")
        except BaseException:
            connection.execute("ROLLBACK")
            raise
    return before


class SessionLock:
    """A session-level advisory lock (released on `release` or when the client dies)."""

    def __init__(self, connection: ServerConnection, purpose: str) -> None:
        self._connection = connection
        self.key = lock_key(connection.raw, purpose)

    def acquire(self, wait: bool = True) -> bool:
        """Take the lock; with ``wait=False`` return False at once if another client has it."""
        if not wait:
            sql = "SELECT pg_try_advisory_lock(%s)"
            return bool(self._connection.raw.execute(sql, (self.key,)).fetchone()[0])
        # A build can take minutes: wait for it without the writers' lock timeout.
        self._connection.raw.execute("SET lock_timeout = 0")
        try:
            self._connection.raw.execute("SELECT pg_advisory_lock(%s)", (self.key,))
        finally:
            self._connection.raw.execute(f"SET lock_timeout = '{LOCK_TIMEOUT}'")
        return True

    def release(self) -> None:
        self._connection.raw.execute("SELECT pg_advisory_unlock(%s)", (self.key,))


@contextmanager
def build_lock(connection: ServerConnection, location: ServerLocation) -> Iterator[bool]:
    """Hold the ``build`` advisory lock; yields whether the database is (still) empty.

    Of several clients finding the database empty at once, one fills it while holding the
    lock and the others then find it filled.
    """
    lock = SessionLock(connection, "build")
    lock.acquire()
    try:
        yield inspect(connection, location) == "empty"
    finally:
        lock.release()


class NotEmpty(InputError):
    """The database to create a knowledge base in holds one (or other tables) already."""


def initialise(
    connection: ServerConnection, location: ServerLocation, make_store: Callable, fill=None
) -> Any:
    """Create the schema in the empty database and run ``fill(store)`` in one transaction.

    ``make_store(connection, name)``: the `Store` class (passed in, since `Store` sits above
    this module).  Under the ``build`` lock (`build_lock`): a failure or a killed client
    leaves the database empty.  Returns what ``fill`` returns.

    Raises
    ------
    NotEmpty
        The database is not empty; nothing was changed.
    """
    with build_lock(connection, location) as empty:
        if not empty:
            raise NotEmpty(f"{location} already holds a knowledge base; nothing was changed")
        store = make_store(connection, str(location))
        with store.transaction():
            create_schema(connection)
            return None if fill is None else fill(store)
