"""Every row of another database checked before ``teachbot db import`` writes anything.

A database received from someone else may hold anything its schema allows, and a crafted
file not even that (constraints can be left out of a hand-made table).  `check_rows` reads
every table of the other database and passes each row through the checks a row of our
own passes when it is made: scene JSON through the scene parser (finite poses within
range, model specs that are built-in names or mesh files), descriptors finite and of the
preset's length, metrics through `load_metric`'s checks, every reference resolvable, no
duplicate id or uid.  The first bad row raises `InputError` naming the user's file, the
table and the row; the import then writes nothing.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.descriptor import get_preset
from teachbot.errors import InputError, ModelLoadError
from teachbot.geometry import BUILTIN_PREFIX, MESH_SUFFIXES, Pose, builtin_names, check_leaf
from teachbot.scene import scene_from_json
from teachbot.store.schema import ANSWERS, LABEL_SOURCES, SESSION_STATES

MAX_TEXT = 10_000  # characters of a name, relation or teacher in an imported row
MAX_NEIGHBOURS = 1000
SCORES = (0, 0.5, 1)


class BadRow(InputError):
    """One row of the imported database that fails a check."""


def query_rows(store: Any, sql: str, parameters=()) -> list[dict[str, Any]]:
    """The rows of a query on ``store`` as dicts keyed by column name."""
    with store._lock:
        cursor = store.connection.execute(sql, parameters)
        names = [d[0] for d in cursor.description]
        return [dict(zip(names, row, strict=True)) for row in cursor.fetchall()]


def _rows(other: Any, table: str) -> list[dict[str, Any]]:
    return query_rows(other, f"SELECT * FROM {table}")


def _fail(table: str, row: dict[str, Any], problem: str) -> BadRow:
    key = row.get("id", row.get("scene_id"))
    where = f"{table} row {key}" if key is not None else f"a {table} row"
    return BadRow(f"{where}: {problem}")


def _text(value: Any, optional: bool = False) -> bool:
    if value is None:
        return optional
    return isinstance(value, str) and 0 < len(value) <= MAX_TEXT


def _integer(value: Any, low: int = 0, high: int = 2**62) -> bool:
    return type(value) is int and low <= value <= high


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def check_model_spec(spec: Any) -> str | None:
    """Why ``spec`` is no model a stored scene may name (``None`` if it is fine).

    A built-in name that this teachbot knows, or an absolute path of a mesh file (it came
    from the other machine; a path such as ``/etc/passwd`` is refused).
    """
    if not isinstance(spec, str) or not spec or len(spec) > MAX_TEXT:
        return "the model must be a non-empty string"
    if spec.startswith(BUILTIN_PREFIX):
        # imported here: the object library pulls in trimesh, which reading a database lacks
        from teachbot.datasets.objects import instance_scale

        try:  # an instance of a family, ``builtin:NAME@SXxSYxSZ``, or a plain model
            if instance_scale(spec) is not None:
                return None
        except ModelLoadError as exc:
            return str(exc)
        if spec[len(BUILTIN_PREFIX) :] not in builtin_names():
            return f"unknown built-in model {spec!r}"
        return None
    path = Path(spec)
    if not path.is_absolute() or path.suffix.lower() not in MESH_SUFFIXES:
        return f"the model {spec!r} is neither a built-in name nor a mesh file path"
    return None


def _unique(table: str, rows: list[dict[str, Any]], key: str) -> None:
    counts = Counter(row[key] for row in rows)
    for row in rows:
        if counts[row[key]] > 1:
            raise _fail(table, row, f"{key} {row[key]!r} appears {counts[row[key]]} times")


def _json(value: Any) -> Any:
    if not isinstance(value, str):
        raise ValueError("not JSON text")
    return json.loads(value)


def _check_objects(rows) -> dict[int, str]:
    _unique("objects", rows, "id")
    _unique("objects", rows, "spec")
    for row in rows:
        problem = check_model_spec(row["spec"])
        if problem:
            raise _fail("objects", row, problem)
    return {row["id"]: row["spec"] for row in rows}


def _check_metrics(rows, load_metric: Callable[[bytes], Any]) -> set[int]:
    _unique("metrics", rows, "id")
    for row in rows:
        if not _text(row["kind"]) or not isinstance(row["blob"], bytes):
            raise _fail("metrics", row, "needs a kind and a blob")
        try:
            get_preset(row["preset"])
            if not isinstance(_json(row["parameters"]), dict):
                raise ValueError
            if row.get("training") is not None and not isinstance(_json(row["training"]), dict):
                raise ValueError
        except (InputError, ValueError, RecursionError):
            raise _fail("metrics", row, "bad preset, parameters or training") from None
        try:
            load_metric(row["blob"])
        except InputError as exc:
            raise _fail("metrics", row, str(exc)) from None
    return {row["id"] for row in rows}


def _check_sessions(rows, metric_ids: set[int]) -> dict[int, dict[str, Any]]:
    _unique("sessions", rows, "id")
    _unique("sessions", rows, "uid")
    sessions = {}
    for row in rows:
        checks = [
            (_text(row["uid"]), "uid must be a string"),
            (_text(row["relation"]) and _text(row["teacher"]), "relation and teacher: text"),
            (row["status"] in SESSION_STATES, f"status {row['status']!r}"),
            (_text(row["started"]) and _text(row["ended"], optional=True), "bad times"),
            (_integer(row["neighbours"], 1, MAX_NEIGHBOURS), "neighbours out of range"),
            (row["decision"] in (None, "prior", "local"), f"decision {row['decision']!r}"),
            (
                row["eps_nn"] is None or (_finite(row["eps_nn"]) and 0 <= row["eps_nn"] <= 1),
                "eps_nn must be in [0, 1]",
            ),
        ]
        for ok, problem in checks:
            if not ok:
                raise _fail("sessions", row, problem)
        for key in ("prior_metric_id", "local_metric_id"):
            if row[key] is not None and row[key] not in metric_ids:
                raise _fail("sessions", row, f"{key} {row[key]!r} names no metric")
        try:
            get_preset(row["preset"])
            check_leaf(row["leaf"])
            demos = _json(row["demos"])
        except (InputError, ValueError, RecursionError) as exc:
            raise _fail("sessions", row, f"bad preset, leaf or demos ({exc})") from None
        if not isinstance(demos, list) or not all(_integer(d) for d in demos):
            raise _fail("sessions", row, "demos must be a list of scene ids")
        if len(set(demos)) != len(demos):
            raise _fail("sessions", row, "a demo appears twice")
        if row["status"] != "asking" and not demos:
            raise _fail("sessions", row, f"a '{row['status']}' session without demos")
        sessions[row["id"]] = {**row, "demos": demos}
    return sessions


def _check_scenes(rows, objects: dict[int, str], sessions) -> dict[int, Any]:
    from teachbot.store.database import scene_content_hash

    _unique("scenes", rows, "id")
    scenes = {}
    for row in rows:
        for key in ("reference_id", "object_id"):
            if row[key] not in objects:
                raise _fail("scenes", row, f"{key} {row[key]!r} names no object")
        if row["session_id"] is not None and row["session_id"] not in sessions:
            raise _fail("scenes", row, f"session {row['session_id']!r} does not exist")
        if not (_text(row["name"]) and _text(row["source"]) and _text(row["relation"], True)):
            raise _fail("scenes", row, "name, source and relation must be text")
        try:
            scene = scene_from_json(_json(row["scene_json"]), "scene", None, check_models=False)
            poses = _json(row["poses"])
            if not isinstance(poses, dict):
                raise ValueError("poses must be an object")
        except InputError as exc:
            raise _fail("scenes", row, f"scene JSON: {exc}") from None
        except (ValueError, RecursionError) as exc:
            raise _fail("scenes", row, f"not JSON ({exc})") from None
        for placement, key in ((scene.reference, "reference_id"), (scene.object, "object_id")):
            problem = check_model_spec(placement.model)
            if problem:
                raise _fail("scenes", row, problem)
            if placement.model != objects[row[key]]:
                raise _fail("scenes", row, f"its JSON and {key} name different models")
        if row["content_hash"] != scene_content_hash(scene):
            raise _fail("scenes", row, "content_hash does not match the scene")
        scenes[row["id"]] = scene
    for session in sessions.values():
        missing = [d for d in session["demos"] if d not in scenes]
        if missing:
            raise _fail("sessions", session, f"demo scene {missing[0]} does not exist")
    return scenes


def _check_descriptors(rows, scenes, expected_length: Callable[[str], int]) -> None:
    seen = Counter((row["scene_id"], row["preset"], row["leaf"]) for row in rows)
    for row in rows:
        if seen[(row["scene_id"], row["preset"], row["leaf"])] > 1:
            raise _fail("descriptors", row, "appears twice")
        if row["scene_id"] not in scenes:
            raise _fail("descriptors", row, "names no scene")
        try:
            get_preset(row["preset"])
            check_leaf(row["leaf"])
        except InputError as exc:
            raise _fail("descriptors", row, str(exc)) from None
        vector = row["vector"]
        length = expected_length(row["preset"])
        if not isinstance(vector, bytes) or len(vector) != 8 * length:
            size = len(vector) // 8 if isinstance(vector, bytes) else "no"
            raise _fail("descriptors", row, f"{size} values, the preset has {length}")
        values = np.frombuffer(vector, dtype="<f8")
        if not np.all(np.isfinite(values)):
            raise _fail("descriptors", row, "holds NaN or infinite values")


def _check_labels(rows, scenes, sessions) -> None:
    for row in rows:
        ok = (
            row["scene_a"] in scenes
            and row["scene_b"] in scenes
            and row["y"] in (0, 1)
            and type(row["y"]) is int
            and row["source"] in LABEL_SOURCES
            and (row["session_id"] is None or row["session_id"] in sessions)
        )
        if not ok:
            raise _fail("labels", row, "bad scenes, value, source or session")
    seen = Counter(
        (min(r["scene_a"], r["scene_b"]), max(r["scene_a"], r["scene_b"]), r["source"])
        for r in rows
    )
    for row in rows:
        key = (min(row["scene_a"], row["scene_b"]), max(row["scene_a"], row["scene_b"]))
        if seen[(*key, row["source"])] > 1:
            raise _fail("labels", row, "the same pair and source appear twice")


def _check_session_rows(queries, answers, results, scenes, sessions, metric_ids) -> None:
    seen = Counter((q["session_id"], q["position"]) for q in queries)
    for q in queries:
        session = sessions.get(q["session_id"])
        ok = (
            session is not None
            and q["scene_id"] in scenes
            and _integer(q["position"])
            and _integer(q["rank"])
            and _integer(q["demo_index"], 0, max(len(session["demos"]) - 1, 0))
            and _finite(q["distance"])
            and q["answer"] in (None, *ANSWERS)
            and seen[(q["session_id"], q["position"])] == 1
        )
        if not ok:
            raise _fail("queries", q, "bad session, scene, position, distance or answer")
    for a in answers:
        ok = (
            a["session_id"] in sessions
            and _integer(a["position"])
            and a["previous"] in (None, *ANSWERS)
            and a["answer"] in ANSWERS
        )
        if not ok:
            raise _fail("answer_log", a, "bad session, position or answer")
    for r in results:
        ok = (
            r["session_id"] in sessions
            and (r["metric_id"] is None or r["metric_id"] in metric_ids)
            and _finite(r["loss"])
            and r["collision_free"] in (None, 0, 1)
            and (r["score"] is None or r["score"] in SCORES)
        )
        if not ok:
            raise _fail("results", r, "bad session, metric, loss, collision flag or score")
        for key in ("reference_model", "object_model"):
            problem = check_model_spec(r[key])
            if problem:
                raise _fail("results", r, problem)
        try:
            pose = _json(r["pose"])
            Pose(np.asarray(pose["translation"], float), np.asarray(pose["rotation"], float))
            if np.max(np.abs(pose["translation"])) > 100:
                raise ValueError("translation beyond 100 m")
        except (InputError, ValueError, TypeError, KeyError, RecursionError) as exc:
            raise _fail("results", r, f"bad pose ({exc})") from None


def check_rows(
    other: Any,
    expected_length: Callable[[str], int],
    load_metric: Callable[[bytes], Any],
) -> None:
    """Check every row of ``other`` (an opened store) before anything is imported.

    Parameters
    ----------
    other : Store
        The other database, opened read-only or from a private copy.
    expected_length : callable
        ``expected_length(preset) -> int``: the descriptor length rows must have.
    load_metric : callable
        Loads a metric blob, raising `InputError` for a bad one (`load_metric`).

    Raises
    ------
    InputError
        For the first bad row, naming its table and id.
    """
    objects = _check_objects(_rows(other, "objects"))
    metric_ids = _check_metrics(_rows(other, "metrics"), load_metric)
    sessions = _check_sessions(_rows(other, "sessions"), metric_ids)
    scenes = _check_scenes(_rows(other, "scenes"), objects, sessions)
    _check_descriptors(_rows(other, "descriptors"), scenes, expected_length)
    _check_labels(_rows(other, "labels"), scenes, sessions)
    _check_session_rows(
        _rows(other, "queries"),
        _rows(other, "answer_log"),
        _rows(other, "results"),
        scenes,
        sessions,
        metric_ids,
    )
