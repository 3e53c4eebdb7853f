"""Verbatim copies between knowledge bases, and their content digests.

``teachbot db export OUT.sqlite`` copies a knowledge base (a server's, or a file's) into a
new SQLite file; ``teachbot db import FILE`` into a database that does not exist yet (a
missing file, an empty server database) copies FILE in the same way: every row of every
table with its id, so the prior stays the prior and sessions resume where they stopped.
(Into an existing knowledge base, ``db import`` merges instead: `teachbot.store.merging`.)

The source is read in one snapshot, so a copy taken while teachers are answering is
consistent; the target is written in one transaction (a file is written to a temporary
name and renamed), so an interrupted copy leaves nothing.

`content_digest` hashes the content of every table in primary-key order (the migration
log, whose times differ, aside): two knowledge bases with equal digests hold the same
scenes, descriptors, labels, sessions, answers, results, metrics and built-in demo sets
(`teachbot.store.demo_sets`; a verbatim copy carries them too).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from teachbot.errors import InputError
from teachbot.store.database import Store
from teachbot.store.dialect import TABLES_WITH_ID, ServerConnection
from teachbot.store.location import Location, ServerLocation, parse_location

# Parents before children (foreign keys); each with its primary key, the copy's order.
TABLE_KEYS: dict[str, str] = {
    "objects": "id",
    "metrics": "id",
    "sessions": "id",
    "scenes": "id",
    "descriptors": "scene_id, preset, leaf",
    "labels": "id",
    "queries": "session_id, position",
    "answer_log": "id",
    "results": "id",
    "studies": "id",
    "study_placements": "study_id, position",
    "demo_sets": "fingerprint, position",
}
BATCH = 5_000


def _is_server(store: Store) -> bool:
    return isinstance(store.connection, ServerConnection)


@contextmanager
def snapshot(store: Store) -> Iterator[None]:
    """A read transaction: everything read inside sees one moment of the database."""
    with store._lock:
        if _is_server(store):
            store.connection.raw.execute("BEGIN ISOLATION LEVEL REPEATABLE READ READ ONLY")
        else:
            store.connection.execute("BEGIN")
        try:
            yield
        finally:
            store.connection.execute("COMMIT")


def _columns(store: Store, table: str) -> list[str]:
    cursor = store.connection.execute(f"SELECT * FROM {table} LIMIT 0")
    return [d[0] for d in cursor.description]


def _rows(store: Store, table: str) -> Iterator[list[tuple]]:
    """The table's rows in primary-key order, in batches (inside a `snapshot`)."""
    sql = f"SELECT * FROM {table} ORDER BY {TABLE_KEYS[table]}"
    if _is_server(store):
        with store.connection.raw.cursor(name=f"teachbot_copy_{table}") as cursor:
            cursor.itersize = BATCH
            cursor.execute(sql)
            while batch := cursor.fetchmany(BATCH):
                yield batch
        return
    cursor = store.connection.execute(sql)
    while batch := cursor.fetchmany(BATCH):
        yield batch


def copy_rows(source: Store, target: Store) -> dict[str, int]:
    """Copy every row of ``source`` into the empty ``target``, inside target's transaction.

    Returns the number of rows per table.
    """
    counts = {}
    with snapshot(source), target.transaction() as db:
        for table in TABLE_KEYS:
            columns = _columns(source, table)
            names = ", ".join(columns)
            counts[table] = 0
            if _is_server(target):
                with db.raw.cursor().copy(f"COPY {table} ({names}) FROM STDIN") as copy:
                    for batch in _rows(source, table):
                        for row in batch:
                            copy.write_row(row)
                        counts[table] += len(batch)
                continue
            marks = ", ".join("?" * len(columns))
            for batch in _rows(source, table):
                db.executemany(f"INSERT INTO {table} ({names}) VALUES ({marks})", batch)
                counts[table] += len(batch)
        if _is_server(target):  # identity columns continue after the copied ids
            for table in sorted(TABLES_WITH_ID):
                db.raw.execute(
                    f"SELECT setval(pg_get_serial_sequence('{table}', 'id'),"
                    f" COALESCE((SELECT MAX(id) FROM {table}), 0) + 1, false)"
                )
    return counts


def _canonical(value: Any) -> Any:
    if isinstance(value, bytes | bytearray | memoryview):
        return {"hex": bytes(value).hex()}
    if isinstance(value, float):
        return repr(value)
    return value


def content_digest(store: Store) -> dict[str, Any]:
    """Rows and a SHA-256 of each table's content, and one digest over all of them."""
    tables = {}
    with snapshot(store):
        for table in TABLE_KEYS:
            digest, count = hashlib.sha256(), 0
            digest.update(json.dumps(_columns(store, table)).encode())
            for batch in _rows(store, table):
                for row in batch:
                    digest.update(json.dumps([_canonical(v) for v in row]).encode() + b"\n")
                count += len(batch)
            tables[table] = {"rows": count, "sha256": digest.hexdigest()}
    overall = hashlib.sha256(json.dumps(tables, sort_keys=True).encode()).hexdigest()
    return {"tables": tables, "sha256": overall}


def copy_database(source: Store, location: Location | str) -> dict[str, int]:
    """Create a knowledge base at ``location`` (a new file, or an empty server database)
    holding a verbatim copy of ``source``.  Returns the rows copied per table.

    Raises
    ------
    InputError
        The file exists, or the server database is not empty.
    """
    location = parse_location(location)
    if isinstance(location, ServerLocation):
        return _copy_to_server(source, location)
    path = Path(location)
    if path.exists():
        raise InputError(f"{path} already exists; nothing was changed")
    if not path.parent.is_dir():
        raise InputError(f"no folder {path.parent} for {path.name}")
    temporary = path.with_name(f".{path.name}.copying-{os.getpid()}")
    try:
        with Store.create_empty(temporary) as target:
            counts = copy_rows(source, target)
        os.replace(temporary, path)
    finally:
        for leftover in (temporary, *(Path(f"{temporary}{s}") for s in ("-wal", "-shm"))):
            leftover.unlink(missing_ok=True)
    return counts


def _copy_to_server(source: Store, location: ServerLocation) -> dict[str, int]:
    from teachbot.store import server

    connection = server.connect(location)
    try:
        return server.initialise(
            connection, location, Store, lambda target: copy_rows(source, target)
        )
    finally:
        connection.close()


@contextmanager
def open_file_read_only(path: Path) -> Iterator[Store]:
    """A teachbot file opened in memory (so it is never modified, not even migrated),
    after the same checks as any ``--db`` and every row's checks (`merging.open_checked`)."""
    from teachbot.store.merging import open_checked

    with open_checked(path) as store:
        yield store
