"""A teaching session's demos against the scenes already stored (DESIGN.md §6).

`teachbot.teaching.TeachingSession.start` takes its steps from here: the demos' descriptors,
identical demos counted once (`distinct_demos`), stored scenes identical to a demo
(`content_hash`, `identical_scene_ids`) never asked about and, when they are of the relation
and in D, reused instead of stored again (`reusable_scenes`, `reused_scenes`), and the
queries of the demos' nearest neighbours (`nearest_queries`).  `demo_relations` says what
each demo of a set looks like, before a session is started with it.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF
from teachbot.scene import Scene
from teachbot.store import Store
from teachbot.teaching_rules import round_robin

# --------------------------------------------------------------------------- identical scenes


def content_hash(scene: Scene) -> str:
    """The scene's content hash as the store keeps it (mesh paths made absolute)."""
    from pathlib import Path

    from teachbot.geometry import BUILTIN_PREFIX
    from teachbot.scene import Placement
    from teachbot.store.database import scene_content_hash

    def stored(placement: Placement) -> Placement:
        model = placement.model
        if not model.startswith(BUILTIN_PREFIX) and scene.base_dir is not None:
            model = str((Path(scene.base_dir) / model).resolve())
        elif not model.startswith(BUILTIN_PREFIX) and Path(model).is_absolute():
            model = str(Path(model).resolve())
        return Placement(model, placement.pose)

    return scene_content_hash(Scene(scene.name, stored(scene.reference), stored(scene.object)))


def identical_scene_ids(store: Store, hashes: Sequence[str]) -> dict[int, str]:
    """Stored scenes whose content hash is one of ``hashes``: id → its hash."""
    found: dict[int, str] = {}
    for value in set(hashes):
        for row in store.query("SELECT id FROM scenes WHERE content_hash = ?", (value,)):
            found[row[0]] = value
    return found


def reusable_scenes(store: Store, hashes: Sequence[str], relation: str) -> dict[str, int]:
    """Stored scenes identical to a demo and of the same relation: hash → the oldest's id.

    Teaching the same demo set twice reuses its scenes instead of storing copies.
    """
    reuse: dict[str, int] = {}
    for value in set(hashes):
        rows = store.query(
            "SELECT id FROM scenes WHERE content_hash = ? AND relation = ? ORDER BY id",
            (value, relation),
        )
        if rows:
            reuse[value] = rows[0][0]
    return reuse


# --------------------------------------------------------------------------- starting a session


def describe_demos(
    demos: Sequence[Scene], descriptors: np.ndarray | None, preset: str, leaf: float
) -> np.ndarray:
    """(len(demos), K): ``descriptors`` when given (checked against the demos), else computed."""
    if descriptors is not None:
        descriptors = np.asarray(descriptors, dtype=np.float64)
        if descriptors.shape[0] != len(demos):
            raise InputError(f"{len(demos)} demos but {descriptors.shape[0]} descriptors")
    if descriptors is None:
        return np.array([scene.descriptor(preset, leaf) for scene in demos])
    return descriptors


def _same(hashes: Sequence[str], demo_X: np.ndarray, i: int, hash_value: str, x) -> bool:
    """Is demo ``i`` identical to a scene of content hash ``hash_value`` and descriptor ``x``?"""
    return hashes[i] == hash_value and bool(np.allclose(demo_X[i], x))


def distinct_demos(
    demos: Sequence[Scene], demo_X: np.ndarray
) -> tuple[list[Scene], list[str], np.ndarray]:
    """Identical demos (same models and poses, so the same descriptor) counted once:
    (demos, their content hashes, their descriptors), in their first order."""
    hashes = [content_hash(scene) for scene in demos]
    keep = [
        i
        for i in range(len(demos))
        if not any(_same(hashes, demo_X, j, hashes[i], demo_X[i]) for j in range(i))
    ]
    return [demos[i] for i in keep], [hashes[i] for i in keep], demo_X[keep]


def reused_scenes(
    store: Store,
    relation: str,
    hashes: Sequence[str],
    demo_X: np.ndarray,
    in_database: Sequence[int],
    preset: str,
    leaf: float,
) -> tuple[set[int], dict[str, int]]:
    """(stored scenes identical to a demo, demo hash → the stored scene reused for it).

    The identical scenes are never asked about (a neighbour at distance 0).  Reused instead
    of stored again: identical scenes of the relation already in D (a copy of an unfinished
    session's demo would stay out of D when this one finishes).
    """
    stored = identical_scene_ids(store, hashes)
    same: set[int] = set()
    if stored:
        ids = sorted(stored)
        for scene_id, x in zip(ids, store.descriptors(ids, preset, leaf), strict=True):
            if any(_same(hashes, demo_X, i, stored[scene_id], x) for i in range(len(hashes))):
                same.add(scene_id)
    known = set(in_database) & same
    reuse = {h: i for h, i in reusable_scenes(store, hashes, relation).items() if i in known}
    return same, reuse


def nearest_queries(
    store: Store,
    prior_id: int,
    demo_X: np.ndarray,
    in_database: Sequence[int],
    neighbours: int,
    preset: str,
    leaf: float,
    exclude: Collection[int] = (),
) -> list[tuple[int, int, int, float]]:
    """The queries of D_NN in asking order (`round_robin`): each demo's ``neighbours``
    nearest scenes of ``in_database`` under the stored metric ``prior_id``, ``exclude``
    (scenes identical to a demo) left out."""
    distances, neighbour_ids = store.nearest_scenes(
        prior_id, demo_X, in_database, neighbours, preset, leaf, exclude
    )
    if neighbour_ids.shape[1] == 0:
        raise InputError(f"{store.path} holds no scenes to ask about")
    return round_robin(neighbour_ids, distances)


# --------------------------------------------------------------------------- demo sets


def demo_relations(
    store: Store, demos: Sequence[Scene], k: int = 5, leaf: float = DEFAULT_LEAF
) -> list[str | None]:
    """What each demo looks like to the robot: the most common relation among its ``k``
    nearest scenes of D under the prior metric (``None`` when D has no relation names).

    Demos of one relation usually look alike; demos that look like different relations were
    probably not meant to be taught together.
    """
    prior_id = store.prior_metric_id()
    preset = store.metric_info(prior_id).preset
    database = store.scene_ids(in_database=True)
    if not database or not demos:
        return [None] * len(demos)
    X = np.array([scene.descriptor(preset, leaf) for scene in demos])
    _, neighbour_ids = store.nearest_scenes(prior_id, X, database, k, preset, leaf)
    relations = dict(zip(database, store.scene_relations(database), strict=True))
    looks = []
    for row in neighbour_ids:
        names = [relations[i] for i in row if relations[i]]
        looks.append(max(sorted(set(names)), key=names.count) if names else None)
    return looks
