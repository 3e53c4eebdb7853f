"""Merging another robot's or teacher's database into this one (``teachbot db import``).

Everything is merged in one transaction: sessions (with their queries, answer history and
imitation results), scenes, descriptors and labels, and the metrics the sessions used.
Duplicates are recognised rather than copied: a scene with the same content hash (models and
poses) maps to the existing scene, a session with the same uid is already here, a metric
with the same kind and bytes is the same metric, and a label already stated by the same
source for the same pair keeps this database's value.  Imported metrics never become the
prior; run ``teachbot retrain`` afterwards.  The other database's built-in demo sets
(`teachbot.store.demo_sets`) are not merged: this one keeps its own, made from this
teachbot's dataset code.

The other file is validated like any ``--db``, then every row of it like a row of our own
(`teachbot.store.import_checks`), before anything is written: one bad row refuses the whole
import in one line naming the user's file and the row.  It is read into memory (a file
with a write-ahead log through a private copy that exists only while the log is folded in),
so it is never modified (not even migrated to this schema version), and a killed import
leaves no copy behind: one left by a killed process is removed by the next import.
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from teachbot.descriptor import get_preset
from teachbot.errors import InputError
from teachbot.store import database, schema, sqlite_files
from teachbot.store.database import Store
from teachbot.store.import_checks import check_rows, query_rows

COPY_PREFIX = "teachbot-import-"


_rows = query_rows


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_copies(folder: Path | None = None) -> list[Path]:
    """Remove the private copies of imports whose process is gone (killed); returns them."""
    folder = Path(folder or tempfile.gettempdir())
    removed = []
    for candidate in folder.glob(f"{COPY_PREFIX}*"):
        pid_text = candidate.name[len(COPY_PREFIX) :].split("-", 1)[0]
        pid = int(pid_text) if pid_text.isdigit() else None
        if pid is not None and pid != os.getpid() and not _process_alive(pid):
            shutil.rmtree(candidate, ignore_errors=True)
            removed.append(candidate)
    return removed


def _snapshot(path: Path) -> bytes:
    """The other database's content, with its write-ahead log folded in, as bytes.

    Without a log the file is read as it is.  With one, the file and its log are copied
    aside (SQLite writes while it folds a log in, and the user's file must not change), the
    copy is switched to a rollback journal, read and removed at once.
    """
    wal = Path(str(path) + "-wal")
    if not wal.exists() or wal.stat().st_size == 0:
        return path.read_bytes()
    folder = Path(tempfile.mkdtemp(prefix=f"{COPY_PREFIX}{os.getpid()}-"))
    try:
        copy = folder / "import.sqlite"
        shutil.copyfile(path, copy)
        shutil.copyfile(wal, Path(str(copy) + "-wal"))
        connection = sqlite3.connect(copy, isolation_level=None)
        try:
            connection.execute("PRAGMA journal_mode = DELETE")
        finally:
            connection.close()
        return copy.read_bytes()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _open_in_memory(path: Path) -> Store:
    """The other database as an in-memory store, checked and migrated there."""
    data = bytearray(_snapshot(path))
    if len(data) >= 20:
        data[18:20] = b"\x01\x01"  # rollback journal: an in-memory database keeps no log
    connection = sqlite3.connect(":memory:", isolation_level=None, check_same_thread=False)
    try:
        connection.deserialize(bytes(data))
        schema.validate_connection(connection, path)
        sqlite_files.check_columns(connection, path)
        schema.migrate(connection)
    except sqlite3.DatabaseError as exc:
        connection.close()
        raise InputError(f"{path} is a corrupt or unreadable database ({exc})") from None
    except BaseException:
        connection.close()
        raise
    return Store(connection, path)


def _descriptor_length(store: Store):
    lengths: dict[str, int] = {}

    def expected(preset: str) -> int:
        if preset not in lengths:
            rows = store.query(
                "SELECT length(vector) FROM descriptors WHERE preset = ? LIMIT 1", (preset,)
            )
            lengths[preset] = rows[0][0] // 8 if rows else get_preset(preset).size
        return lengths[preset]

    return expected


@contextmanager
def open_checked(other_path: str | Path, expected_length=None) -> Iterator[Store]:
    """Another teachbot file, in memory, after the file checks and every row's checks.

    Parameters
    ----------
    other_path : path
        The file the user named (never modified, never copied to stay on disk).
    expected_length : callable, optional
        ``expected_length(preset) -> int``, the descriptor length rows must have; by
        default the length of the file's own first descriptor of that preset (all of one
        preset must agree).

    Raises
    ------
    InputError
        Naming the user's file (and the row, for a bad row); nothing was imported.
    """
    other_path = Path(other_path)
    remove_stale_copies()
    if not sqlite_files.check_database_path(other_path):
        raise InputError(f"no database at {other_path}")
    schema.check_file_header(other_path)
    with _open_in_memory(other_path) as other:
        try:
            check_rows(other, expected_length or _descriptor_length(other), database._load_metric)
        except InputError as exc:
            raise InputError(f"{other_path}: {exc}; nothing was imported") from None
        yield other


def import_database(store: Store, other_path: str | Path) -> dict[str, Any]:
    """Merge the database at ``other_path`` into ``store``.

    Every row of the other database is checked first (`check_rows`); descriptors must
    have the length of this database's descriptors of the same preset (or the preset's).

    Returns
    -------
    dict
        Per kind of row (sessions, scenes, labels, metrics): how many were imported and how
        many were recognised as duplicates.

    Raises
    ------
    InputError
        The other file is missing, not a teachbot database, corrupt, newer, this one, or
        holds a row that fails a check (the message names the file and the row).
    """
    other_path = Path(other_path)
    if other_path.resolve() == Path(store.path).resolve():
        raise InputError("cannot import a database into itself")
    with open_checked(other_path, _descriptor_length(store)) as other:
        report = _merge(store, other)
    report["source"] = str(other_path)
    return report


def _merge(store: Store, other: Store) -> dict[str, Any]:
    counts = {kind: {"imported": 0, "duplicates": 0} for kind in ("sessions", "scenes", "labels")}
    counts["metrics"] = {"imported": 0, "duplicates": 0}
    with store.transaction() as db:
        sessions = _rows(other, "SELECT * FROM sessions ORDER BY id")
        known_uids = {r[0] for r in store.query("SELECT uid FROM sessions")}
        new_sessions = [s for s in sessions if s["uid"] not in known_uids]
        counts["sessions"]["duplicates"] = len(sessions) - len(new_sessions)

        metric_map = _merge_metrics(store, other, new_sessions, counts["metrics"])
        session_map: dict[int, int] = {}
        for row in new_sessions:
            session_map[row["id"]] = db.execute(
                "INSERT INTO sessions(uid, relation, teacher, status, started, ended, neighbours,"
                " preset, leaf, eps_nn, decision, prior_metric_id, local_metric_id, demos)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, '[]')",
                (
                    row["uid"],
                    row["relation"],
                    row["teacher"],
                    row["status"],
                    row["started"],
                    row["ended"],
                    row["neighbours"],
                    row["preset"],
                    row["leaf"],
                    row["eps_nn"],
                    row["decision"],
                    metric_map.get(row["prior_metric_id"]),
                    metric_map.get(row["local_metric_id"]),
                ),
            ).lastrowid
        counts["sessions"]["imported"] = len(session_map)

        scene_map = _merge_scenes(store, other, session_map, counts["scenes"])
        for old_id, new_id in session_map.items():
            demos = json.loads(
                other.query("SELECT demos FROM sessions WHERE id = ?", (old_id,))[0][0]
            )
            db.execute(
                "UPDATE sessions SET demos = ? WHERE id = ?",
                (json.dumps([scene_map[d] for d in demos]), new_id),
            )
        _merge_session_rows(store, other, session_map, scene_map, metric_map)
        _merge_labels(store, other, session_map, scene_map, counts["labels"])
    return counts


def _merge_metrics(store: Store, other: Store, sessions, count) -> dict[int, int]:
    wanted = set()
    for row in sessions:
        wanted.update(i for i in (row["prior_metric_id"], row["local_metric_id"]) if i is not None)
    for session in sessions:
        wanted.update(
            r[0]
            for r in other.query(
                "SELECT metric_id FROM results WHERE session_id = ? AND metric_id IS NOT NULL",
                (session["id"],),
            )
        )
    existing = {
        (kind, bytes(blob)): i
        for i, kind, blob in store.query("SELECT id, kind, blob FROM metrics")
    }
    mapping = {}
    for row in _rows(other, "SELECT * FROM metrics ORDER BY id"):
        if row["id"] not in wanted:
            continue
        key = (row["kind"], bytes(row["blob"]))
        if key in existing:
            mapping[row["id"]] = existing[key]
            count["duplicates"] += 1
            continue
        mapping[row["id"]] = store.execute(
            "INSERT INTO metrics(kind, parameters, preset, blob, is_prior, created, note, training)"
            " VALUES (?, ?, ?, ?, 0, ?, ?, ?)",
            (
                row["kind"],
                row["parameters"],
                row["preset"],
                row["blob"],
                row["created"],
                f"imported: {row['note'] or 'metric'}",
                row["training"],
            ),
        ).lastrowid
        existing[key] = mapping[row["id"]]
        count["imported"] += 1
    return mapping


def _merge_scenes(store: Store, other: Store, session_map, count) -> dict[int, int]:
    existing: dict[str, int] = {}
    for scene_id, content_hash in store.query("SELECT id, content_hash FROM scenes ORDER BY id"):
        existing.setdefault(content_hash, scene_id)
    other_objects = dict(other.query("SELECT id, spec FROM objects"))
    mapping: dict[int, int] = {}
    inserted = []
    for row in _rows(other, "SELECT * FROM scenes ORDER BY id"):
        if row["content_hash"] in existing:
            mapping[row["id"]] = existing[row["content_hash"]]
            count["duplicates"] += 1
            continue
        if row["session_id"] is not None and row["session_id"] not in session_map:
            # a demo of a session that is already here is already here too
            raise InputError(
                f"scene {row['id']} of the imported database has no matching scene here"
            )
        new_id = store.execute(
            "INSERT INTO scenes(name, reference_id, object_id, poses, relation, source,"
            " session_id, scene_json, content_hash, created, label_group)"
            " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                row["name"],
                store.object_id(other_objects[row["reference_id"]]),
                store.object_id(other_objects[row["object_id"]]),
                row["poses"],
                row["relation"],
                row["source"],
                session_map.get(row["session_id"]),
                row["scene_json"],
                row["content_hash"],
                row["created"],
                row.get("label_group"),
            ),
        ).lastrowid
        mapping[row["id"]] = existing[row["content_hash"]] = new_id
        inserted.append(row["id"])
        count["imported"] += 1
    for old_id in inserted:
        for row in _rows(other, "SELECT * FROM descriptors WHERE scene_id = ?", (old_id,)):
            store.execute(
                "INSERT OR IGNORE INTO descriptors(scene_id, preset, leaf, preset_json, vector)"
                " VALUES (?, ?, ?, ?, ?)",
                (mapping[old_id], row["preset"], row["leaf"], row["preset_json"], row["vector"]),
            )
    return mapping


def _merge_session_rows(store: Store, other: Store, session_map, scene_map, metric_map) -> None:
    for old_id, new_id in session_map.items():
        for q in _rows(other, "SELECT * FROM queries WHERE session_id = ?", (old_id,)):
            store.execute(
                "INSERT INTO queries(session_id, position, demo_index, scene_id, rank, distance,"
                " answer, answered_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    new_id,
                    q["position"],
                    q["demo_index"],
                    scene_map[q["scene_id"]],
                    q["rank"],
                    q["distance"],
                    q["answer"],
                    q["answered_at"],
                ),
            )
        for a in _rows(
            other, "SELECT * FROM answer_log WHERE session_id = ? ORDER BY id", (old_id,)
        ):
            store.execute(
                "INSERT INTO answer_log(session_id, position, previous, answer, at)"
                " VALUES (?, ?, ?, ?, ?)",
                (new_id, a["position"], a["previous"], a["answer"], a["at"]),
            )
        for r in _rows(other, "SELECT * FROM results WHERE session_id = ? ORDER BY id", (old_id,)):
            store.execute(
                "INSERT INTO results(session_id, metric_id, reference_model, object_model, pose,"
                " loss, collision_free, score, created, scene_id, search_options)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    new_id,
                    metric_map.get(r["metric_id"]),
                    r["reference_model"],
                    r["object_model"],
                    r["pose"],
                    r["loss"],
                    r["collision_free"],
                    r["score"],
                    r["created"],
                    scene_map.get(r.get("scene_id")),  # the scored placement's scene
                    r.get("search_options"),
                ),
            )


def _merge_labels(store: Store, other: Store, session_map, scene_map, count) -> None:
    rows = other.query("SELECT scene_a, scene_b, y, source, session_id FROM labels")
    new = []
    for a, b, y, source, session_id in rows:
        if session_id is not None and session_id not in session_map:
            count["duplicates"] += 1  # the session, and so its labels, is already here
            continue
        a, b = scene_map[a], scene_map[b]
        if a == b:
            count["duplicates"] += 1
            continue
        new.append((min(a, b), max(a, b), y, source, session_map.get(session_id)))
    before = store.count("labels")
    store.connection.executemany(
        "INSERT INTO labels(scene_a, scene_b, y, source, session_id) VALUES (?, ?, ?, ?, ?)"
        " ON CONFLICT(scene_a, scene_b, source) DO NOTHING",
        new,
    )
    imported = store.count("labels") - before
    count["imported"] += imported
    count["duplicates"] += len(new) - imported
