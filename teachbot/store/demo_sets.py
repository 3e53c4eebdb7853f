"""The start screen's built-in demo sets, kept in the knowledge base (table ``demo_sets``).

The teaching app offers the first few scenes of each held-out relation of the synthetic
dataset (DESIGN.md §9) as ready-made demonstrations.  Making them means generating the
dataset (~5 s), so they are made once and read on every later start: when the default
database is built (the dataset is at hand then, `building.build_default_database`), or on
the first start with a database that has none (an older schema, a database built from
other data).  The first start writes them under the store's write lock after checking
again that no other process did meanwhile; the dataset itself is generated outside the
lock, so readers and other writers never wait on it.

Rows carry a fingerprint of what they were made from (the dataset code, the demos per
relation, the seed): a teachbot whose dataset code differs makes them again and replaces
them.  A database may come from someone else, so rows are parsed and checked as a scene
file is (`teachbot.scene.scene_from_json`; built-in models only, never a mesh path), never
unpickled; rows that fail the checks are made again and replaced.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teachbot.errors import InputError
from teachbot.geometry import BUILTIN_PREFIX
from teachbot.scene import Scene, scene_from_json
from teachbot.store.import_checks import MAX_TEXT, check_model_spec
from teachbot.store.schema import now

FORMAT = "teachbot-demo-sets/1"
DEMOS_PER_RELATION = 3
MAX_SETS = 100  # rows read at most; more means the table is not ours
MAX_SCENES = 100  # scenes of one set


@dataclass(frozen=True)
class BuiltinDemos:
    """The demo scenes of one held-out relation."""

    relation: str
    scenes: tuple[Scene, ...]


def fingerprint(per_relation: int = DEMOS_PER_RELATION, seed: int = 0) -> str:
    """What the demo sets are made from: the dataset code, the demos per relation, the seed."""
    import teachbot.datasets

    digest = hashlib.sha256(f"{FORMAT} {per_relation} {seed}".encode())
    for source in sorted(Path(teachbot.datasets.__file__).parent.glob("*.py")):
        digest.update(source.read_bytes())
    return digest.hexdigest()


def from_dataset(dataset: Any, per_relation: int = DEMOS_PER_RELATION) -> list[BuiltinDemos]:
    """The first ``per_relation`` held-out scenes of each held-out relation of ``dataset``."""
    from teachbot.datasets import HELD_OUT_RELATIONS

    sets = []
    for relation in HELD_OUT_RELATIONS:
        scenes = [
            scene
            for scene, held in zip(dataset.scenes, dataset.held_out, strict=True)
            if held and scene.relation == relation
        ][:per_relation]
        if scenes:
            sets.append(BuiltinDemos(relation, tuple(scenes)))
    return sets


def generate(per_relation: int = DEMOS_PER_RELATION, seed: int = 0) -> list[BuiltinDemos]:
    """Make the demo sets from the default dataset (slow: generates it)."""
    from teachbot.datasets import default_dataset

    return from_dataset(default_dataset(seed=seed), per_relation)


def parse_row(relation: Any, scenes: Any, where: str) -> BuiltinDemos:
    """One stored row as demos, checked as a scene file is.

    Raises
    ------
    InputError
        Naming ``where`` and what is wrong.
    """
    if not isinstance(relation, str) or not 0 < len(relation) <= MAX_TEXT:
        raise InputError(f"{where}: the relation must be a non-empty string")
    try:
        documents = json.loads(scenes) if isinstance(scenes, str) else None
    except (ValueError, RecursionError):
        documents = None
    if not isinstance(documents, list) or not 0 < len(documents) <= MAX_SCENES:
        raise InputError(f"{where}: scenes must be a JSON list of 1 to {MAX_SCENES} scenes")
    parsed = []
    for number, document in enumerate(documents, start=1):
        scene = scene_from_json(document, f"{where}, scene {number}", None, check_models=False)
        for placement in (scene.reference, scene.object):
            model = placement.model
            problem = (
                check_model_spec(model)
                if model.startswith(BUILTIN_PREFIX)
                else f"{model!r} is not a built-in model"
            )
            if problem:
                raise InputError(f"{where}, scene {number}: {problem}")
        parsed.append(scene)
    return BuiltinDemos(relation, tuple(parsed))


def read(store: Any, key: str) -> list[BuiltinDemos] | None:
    """The demo sets stored with fingerprint ``key``; ``None`` if there are none or a row
    fails its checks."""
    rows = store.query(
        "SELECT position, relation, scenes FROM demo_sets WHERE fingerprint = ?"
        " ORDER BY position LIMIT ?",
        (key, MAX_SETS + 1),
    )
    if not rows or len(rows) > MAX_SETS or [r[0] for r in rows] != list(range(len(rows))):
        return None
    try:
        return [parse_row(relation, scenes, f"demo set {p + 1}") for p, relation, scenes in rows]
    except InputError:
        return None  # someone else's rows: made again and replaced


def write(store: Any, key: str, sets: Sequence[BuiltinDemos]) -> None:
    """Replace the stored demo sets by ``sets`` (one transaction)."""
    created = now()
    with store.transaction() as db:
        db.execute("DELETE FROM demo_sets")
        db.executemany(
            "INSERT INTO demo_sets(fingerprint, position, relation, scenes, created)"
            " VALUES (?, ?, ?, ?, ?)",
            [
                (
                    key,
                    position,
                    item.relation,
                    json.dumps([s.to_json() for s in item.scenes]),
                    created,
                )
                for position, item in enumerate(sets)
            ],
        )


def _cannot_write(exc: BaseException) -> bool:
    """Whether ``exc`` is the database refusing a write (a read-only file or role)."""
    return isinstance(exc, sqlite3.Error) or type(exc).__module__.startswith("psycopg")


def builtin_demo_sets(
    store: Any, per_relation: int = DEMOS_PER_RELATION, seed: int = 0
) -> list[BuiltinDemos]:
    """The built-in demo sets: read from ``store``, or made and stored there the first time.

    The dataset is generated outside any lock; the write then re-checks under the write
    lock, so of two first starts at once one stores them.  A database that refuses the
    write still gets the sets shown (made again on the next start).
    """
    key = fingerprint(per_relation, seed)
    stored = read(store, key)
    if stored is not None:
        return stored
    sets = generate(per_relation, seed)
    if not sets:
        return sets
    try:
        with store.transaction():
            if read(store, key) is None:  # not stored by another process meanwhile
                write(store, key, sets)
    except Exception as exc:
        if not _cannot_write(exc):
            raise
    return sets
