"""The database schema, its migrations, and the checks that run before a file is touched.

A teachbot database is an SQLite file whose header carries ``PRAGMA application_id`` =
`APPLICATION_ID` and ``PRAGMA user_version`` = the schema version.  A file given with
``--db`` may come from someone else, so `check_file_header` reads those header fields from
the raw bytes before SQLite ever opens the file, and `validate_connection` checks them again
together with the expected tables and SQLite's own consistency check.  Nothing is written
until both have passed.
"""

from __future__ import annotations

import re
import sqlite3
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

from teachbot.errors import InputError

APPLICATION_ID = 0x54424F54  # "TBOT"
SCHEMA_VERSION = 7
SQLITE_MAGIC = b"SQLite format 3\x00"

ANSWERS = ("yes", "no", "skipped")
LABEL_SOURCES = ("dataset", "teacher", "implied")
SESSION_STATES = ("asking", "decided", "placed", "scored", "finished")

_V1 = """
CREATE TABLE migrations (
    version     INTEGER PRIMARY KEY,
    description TEXT NOT NULL,
    applied_at  TEXT NOT NULL
);
CREATE TABLE objects (
    id   INTEGER PRIMARY KEY,
    spec TEXT NOT NULL UNIQUE,          -- builtin:NAME or an absolute mesh path
    name TEXT NOT NULL
);
CREATE TABLE metrics (
    id         INTEGER PRIMARY KEY,
    kind       TEXT NOT NULL,           -- lmnn, chi2-lmnn, gb-lmnn, euclidean, ...
    parameters TEXT NOT NULL,           -- JSON
    preset     TEXT NOT NULL,           -- descriptor preset the metric was fitted for
    blob       BLOB NOT NULL,           -- teachbot.metrics npz bytes (no pickle)
    is_prior   INTEGER NOT NULL DEFAULT 0 CHECK (is_prior IN (0, 1)),
    created    TEXT NOT NULL,
    note       TEXT
);
CREATE TABLE sessions (
    id              INTEGER PRIMARY KEY,
    uid             TEXT NOT NULL UNIQUE,   -- recognises a session imported twice
    relation        TEXT NOT NULL,
    teacher         TEXT NOT NULL,
    status          TEXT NOT NULL
                    CHECK (status IN ('asking', 'decided', 'placed', 'scored', 'finished')),
    started         TEXT NOT NULL,
    ended           TEXT,
    neighbours      INTEGER NOT NULL,       -- Q
    preset          TEXT NOT NULL,
    leaf            REAL NOT NULL,
    eps_nn          REAL,
    decision        TEXT CHECK (decision IN ('prior', 'local')),
    prior_metric_id INTEGER REFERENCES metrics(id),
    local_metric_id INTEGER REFERENCES metrics(id),
    demos           TEXT NOT NULL DEFAULT '[]'  -- JSON list of scene ids, in demo order
);
CREATE TABLE scenes (
    id           INTEGER PRIMARY KEY,
    name         TEXT NOT NULL,
    reference_id INTEGER NOT NULL REFERENCES objects(id),
    object_id    INTEGER NOT NULL REFERENCES objects(id),
    poses        TEXT NOT NULL,            -- JSON {"reference": pose, "object": pose}
    relation     TEXT,
    source       TEXT NOT NULL,
    session_id   INTEGER REFERENCES sessions(id),  -- the session that demonstrated it
    scene_json   TEXT NOT NULL,            -- the teachbot-scene/1 document
    content_hash TEXT NOT NULL,            -- models + poses; recognises duplicates on import
    created      TEXT NOT NULL
);
CREATE INDEX scenes_by_hash ON scenes(content_hash);
CREATE INDEX scenes_by_session ON scenes(session_id);
CREATE TABLE descriptors (
    scene_id    INTEGER NOT NULL REFERENCES scenes(id) ON DELETE CASCADE,
    preset      TEXT NOT NULL,
    leaf        REAL NOT NULL,
    preset_json TEXT NOT NULL,             -- a changed preset definition invalidates the cache
    vector      BLOB NOT NULL,             -- float64, little endian
    PRIMARY KEY (scene_id, preset, leaf)
);
CREATE TABLE labels (
    id         INTEGER PRIMARY KEY,
    scene_a    INTEGER NOT NULL REFERENCES scenes(id),
    scene_b    INTEGER NOT NULL REFERENCES scenes(id),
    y          INTEGER NOT NULL CHECK (y IN (0, 1)),
    source     TEXT NOT NULL CHECK (source IN ('dataset', 'teacher', 'implied')),
    session_id INTEGER REFERENCES sessions(id),
    CHECK (scene_a < scene_b),
    UNIQUE (scene_a, scene_b, source)
);
CREATE INDEX labels_by_session ON labels(session_id);
CREATE TABLE queries (
    session_id  INTEGER NOT NULL REFERENCES sessions(id),
    position    INTEGER NOT NULL,
    demo_index  INTEGER NOT NULL,
    scene_id    INTEGER NOT NULL REFERENCES scenes(id),
    rank        INTEGER NOT NULL,
    distance    REAL NOT NULL,
    answer      TEXT CHECK (answer IN ('yes', 'no', 'skipped')),
    answered_at TEXT,
    PRIMARY KEY (session_id, position),
    UNIQUE (session_id, scene_id)
);
-- Every answer, skip and change in order, so that undo restores what was there before.
CREATE TABLE answer_log (
    id         INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    position   INTEGER NOT NULL,
    previous   TEXT,
    answer     TEXT NOT NULL,
    at         TEXT NOT NULL
);
CREATE TABLE results (
    id              INTEGER PRIMARY KEY,
    session_id      INTEGER NOT NULL REFERENCES sessions(id),
    metric_id       INTEGER REFERENCES metrics(id),
    reference_model TEXT NOT NULL,
    object_model    TEXT NOT NULL,
    pose            TEXT NOT NULL,         -- JSON {"translation", "rotation"}
    loss            REAL NOT NULL,
    collision_free  INTEGER,
    score           REAL CHECK (score IN (0, 0.5, 1)),
    created         TEXT NOT NULL
);
"""

EXPECTED_TABLES = frozenset(
    {
        "migrations",
        "objects",
        "metrics",
        "sessions",
        "scenes",
        "descriptors",
        "labels",
        "queries",
        "answer_log",
        "results",
    }
)


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def _statements(script: str) -> list[str]:
    """Split a script into statements (``executescript`` would commit the open transaction)."""
    statements, current = [], ""
    for line in script.splitlines(keepends=True):
        current += line
        if sqlite3.complete_statement(current):
            statements.append(current.strip())
            current = ""
    return statements


def _run_script(connection: sqlite3.Connection, script: str) -> None:
    for statement in _statements(script):
        connection.execute(statement)


def _migrate_to_v1(connection: sqlite3.Connection) -> None:
    _run_script(connection, _V1)


def _migrate_to_v2(connection: sqlite3.Connection) -> None:
    # What a metric was trained on ({"scenes": N, "labels": M}), so that `teachbot retrain`
    # can say how much the database grew since the previous prior.
    connection.execute("ALTER TABLE metrics ADD COLUMN training TEXT")


_V3 = """
-- The scene a scored placement became (good: similar to the session's demos, wrong:
-- dissimilar, half: stored without labels); see `teachbot.placements`.
ALTER TABLE results ADD COLUMN scene_id INTEGER REFERENCES scenes(id);
CREATE INDEX results_by_scene ON results(scene_id);
-- The interactive experiment (paper §7.F): a teacher scores, blind and in random order,
-- the placements each metric makes for one session's demos (`teachbot.study`).
CREATE TABLE studies (
    id              INTEGER PRIMARY KEY,
    session_id      INTEGER NOT NULL REFERENCES sessions(id),
    teacher         TEXT NOT NULL,
    reference_model TEXT NOT NULL,
    object_model    TEXT NOT NULL,
    seed            INTEGER NOT NULL,
    started         TEXT NOT NULL,
    ended           TEXT
);
CREATE INDEX studies_by_session ON studies(session_id);
CREATE TABLE study_placements (
    study_id    INTEGER NOT NULL REFERENCES studies(id),
    position    INTEGER NOT NULL,          -- the (random) order shown
    method      TEXT NOT NULL,             -- metric kind, never shown before the report
    pose        TEXT,                      -- JSON {"translation", "rotation"}; NULL: none found
    loss        REAL,
    score       REAL CHECK (score IN (0, 0.5, 1)),
    human       INTEGER CHECK (human IN (0, 1)),  -- "could a person have made this?"
    scored_at   TEXT,
    PRIMARY KEY (study_id, position),
    UNIQUE (study_id, method)
);
"""


def _migrate_to_v3(connection: sqlite3.Connection) -> None:
    _run_script(connection, _V3)


def _migrate_to_v4(connection: sqlite3.Connection) -> None:
    # Relation classes of dataset scenes as one value per scene instead of N² label rows:
    # scenes sharing a label group are similar, scenes of different groups dissimilar.
    connection.execute("ALTER TABLE scenes ADD COLUMN label_group TEXT")


def _migrate_to_v5(connection: sqlite3.Connection) -> None:
    # How each placement was searched (`teachbot.imitation.SearchOptions.to_json`), so that
    # review can say it; NULL for results stored before.
    connection.execute("ALTER TABLE results ADD COLUMN search_options TEXT")


_V6 = """
-- The start screen's built-in demo sets (`teachbot.store.demo_sets`): made from the
-- synthetic dataset once, read on every later start.
CREATE TABLE demo_sets (
    fingerprint TEXT NOT NULL,          -- what they were made from (dataset code, seed)
    position    INTEGER NOT NULL,       -- their order on the start screen
    relation    TEXT NOT NULL,
    scenes      TEXT NOT NULL,          -- JSON list of teachbot-scene/1 documents
    created     TEXT NOT NULL,
    PRIMARY KEY (fingerprint, position)
);
"""


def _migrate_to_v6(connection: sqlite3.Connection) -> None:
    _run_script(connection, _V6)


_PLAIN_ID = re.compile(r"\bid\s+INTEGER\s+PRIMARY\s+KEY\b(?!\s+AUTOINCREMENT)")


def _migrate_to_v7(connection) -> None:
    # SQLite gives a new row the id of a deleted last row unless the key is AUTOINCREMENT,
    # and a scene id must never stand for two scenes: what a long-lived store keeps per id
    # (descriptors, D prepared by a metric) would answer for the wrong scene.  SQLite cannot
    # alter a key, so the table is rebuilt (its documented procedure; `migrate` turns the
    # foreign keys off around it).  A server's identity column never reuses a value.
    if not isinstance(connection, sqlite3.Connection):
        return
    (table_sql,) = connection.execute(
        "SELECT sql FROM sqlite_master WHERE type = 'table' AND name = 'scenes'"
    ).fetchone()
    indexes = [
        row[0]
        for row in connection.execute(
            "SELECT sql FROM sqlite_master WHERE type = 'index' AND tbl_name = 'scenes'"
            " AND sql IS NOT NULL"
        )
    ]
    rebuilt = _PLAIN_ID.sub("id INTEGER PRIMARY KEY AUTOINCREMENT", table_sql, count=1)
    rebuilt = re.sub(r"^CREATE TABLE\s+\"?scenes\"?", "CREATE TABLE scenes_v7", rebuilt)
    connection.execute(rebuilt)
    connection.execute("INSERT INTO scenes_v7 SELECT * FROM scenes")
    connection.execute("DROP TABLE scenes")
    connection.execute("ALTER TABLE scenes_v7 RENAME TO scenes")
    for sql in indexes:
        connection.execute(sql)
    broken = connection.execute("PRAGMA foreign_key_check").fetchall()
    if broken:
        raise sqlite3.IntegrityError(f"foreign keys broken by the rebuild of scenes: {broken[:3]}")


# version -> (description, function bringing the schema from version - 1 to version)
MIGRATIONS: dict[int, tuple[str, Callable[[sqlite3.Connection], None]]] = {
    1: (
        "objects, scenes, descriptors, labels, sessions, queries, results, metrics",
        _migrate_to_v1,
    ),
    2: ("metrics.training: the scenes and labels a metric was trained on", _migrate_to_v2),
    3: ("results.scene_id (scored placements as scenes); studies", _migrate_to_v3),
    4: ("scenes.label_group: dataset relation classes without N² label rows", _migrate_to_v4),
    5: ("results.search_options: how each placement was searched", _migrate_to_v5),
    6: ("demo_sets: the start screen's built-in demo sets", _migrate_to_v6),
    7: ("scenes.id AUTOINCREMENT: a deleted scene's id is never given again", _migrate_to_v7),
}


def migrate(connection: sqlite3.Connection) -> int:
    """Bring the schema up to `SCHEMA_VERSION`, one migration per transaction.

    Returns
    -------
    int
        The schema version the database had before.
    """
    before = connection.execute("PRAGMA user_version").fetchone()[0]
    # A table rebuild (v7) drops a table others refer to: foreign keys off around the
    # steps (outside a transaction, the only place SQLite lets them change); each rebuild
    # checks them before its commit.
    enforced = connection.execute("PRAGMA foreign_keys").fetchone()[0]
    connection.execute("PRAGMA foreign_keys = OFF")
    try:
        for version in range(before + 1, SCHEMA_VERSION + 1):
            description, step = MIGRATIONS[version]
            connection.execute("BEGIN IMMEDIATE")
            try:
                step(connection)
                connection.execute(
                    "INSERT INTO migrations(version, description, applied_at) VALUES (?, ?, ?)",
                    (version, description, now()),
                )
                connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                connection.execute(f"PRAGMA user_version = {version}")
                connection.execute("COMMIT")
            except BaseException:
                connection.execute("ROLLBACK")
                raise
    finally:
        connection.execute(f"PRAGMA foreign_keys = {'ON' if enforced else 'OFF'}")
    if before < SCHEMA_VERSION:
        # Write the new header into the main file now, so that `check_file_header` (which
        # reads the file's bytes, not the write-ahead log) sees this version.
        connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    return before


def _not_teachbot(path: Path, why: str) -> InputError:
    return InputError(f"{path} is not a teachbot database ({why}); nothing was changed")


def check_file_header(path: Path) -> None:
    """Refuse a file that is not a teachbot database of a schema this version can read.

    Reads only the raw header bytes, so a refused file is never opened by SQLite.

    Raises
    ------
    InputError
        Not an SQLite file, another application's database, or a newer schema.
    """
    try:
        with open(path, "rb") as handle:
            header = handle.read(100)
    except OSError as exc:
        raise InputError(f"cannot read database {path}: {exc.strerror or exc}") from None
    if len(header) < 100 or header[:16] != SQLITE_MAGIC:
        raise _not_teachbot(path, "not an SQLite file")
    user_version = int.from_bytes(header[60:64], "big")
    application_id = int.from_bytes(header[68:72], "big")
    if application_id != APPLICATION_ID:
        raise _not_teachbot(path, f"SQLite application id {application_id:#x}")
    _check_version(path, user_version)


def _check_version(path: Path, user_version: int) -> None:
    if user_version > SCHEMA_VERSION:
        raise InputError(
            f"{path} has database schema version {user_version}, newer than this teachbot "
            f"reads ({SCHEMA_VERSION}): upgrade teachbot; nothing was changed"
        )
    if user_version < 1:
        raise _not_teachbot(path, "no schema version")


def validate_connection(connection: sqlite3.Connection, path: Path) -> None:
    """Check an opened file again from inside SQLite, before anything is written.

    Raises
    ------
    InputError
        Corrupt file, foreign application id, newer schema or missing tables.
    """
    try:
        application_id = connection.execute("PRAGMA application_id").fetchone()[0]
        user_version = connection.execute("PRAGMA user_version").fetchone()[0]
        if application_id != APPLICATION_ID:
            raise _not_teachbot(path, f"SQLite application id {application_id:#x}")
        _check_version(path, user_version)
        check = connection.execute("PRAGMA quick_check").fetchall()
        if [row[0] for row in check] != ["ok"]:
            raise InputError(
                f"{path} is a corrupt teachbot database ({check[0][0]}); nothing was changed"
            )
        tables = {
            row[0]
            for row in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        }
    except sqlite3.DatabaseError as exc:
        raise InputError(
            f"{path} is a corrupt or unreadable database ({exc}); nothing was changed"
        ) from None
    missing = EXPECTED_TABLES - tables
    if missing:
        raise _not_teachbot(path, f"missing tables: {', '.join(sorted(missing))}")
