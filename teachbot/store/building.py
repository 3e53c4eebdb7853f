"""The default database: the synthetic dataset's base scenes with an LMNN prior.

Built on first use, deterministically and only once: the build runs under an exclusive lock
file (``fcntl.flock``, released by the kernel if the builder dies) into a temporary file in
the same folder, which is renamed over the target only when complete.  A crash mid-build
leaves no half-made database, and a second process waiting on the lock opens the finished
file instead of building again.

The start screen's built-in demo sets are made from the same dataset and stored with it
(`teachbot.store.demo_sets`), so no start has to generate the dataset again.

Dataset labels are label groups: each base scene's relation is its group (similar to its
group, dissimilar to the others), one value per scene instead of a row per pair.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET
from teachbot.geometry import DEFAULT_LEAF
from teachbot.scene import Scene
from teachbot.store import demo_sets
from teachbot.store.database import Store
from teachbot.store.location import ServerLocation

Progress = Callable[[str], None] | None
PRIOR_KIND = "lmnn"


def _say(progress: Progress, message: str) -> None:
    if progress is not None:
        progress(message)


def relation_similarity(relations: Sequence[str | None]) -> np.ndarray:
    """Y from relation names: 1 same relation, 0 different, NaN where a name is unknown."""
    names = np.array([r if r is not None else "" for r in relations], dtype=object)
    Y = (names[:, None] == names[None, :]).astype(float)
    unknown = np.array([r is None for r in relations])
    Y[unknown, :] = np.nan
    Y[:, unknown] = np.nan
    np.fill_diagonal(Y, 1.0)
    return Y


def relation_labels(relations: Sequence[str | None]) -> Any:
    """Sparse labels from relation names: one group per relation (`None`: unlabelled)."""
    from teachbot.metrics.labels import Labels

    return Labels.from_relations(relations)


def populate(
    store: Store,
    scenes: Sequence[Scene],
    descriptors: np.ndarray,
    prior: Any,
    *,
    preset: str = DEFAULT_PRESET,
    leaf: float = DEFAULT_LEAF,
    source: str = "dataset",
) -> list[int]:
    """Fill an empty store: scenes, their descriptors, dataset labels, the prior metric.

    Parameters
    ----------
    scenes : scenes with ``relation`` set.
    descriptors : (N, K) array, row i for scene i under ``preset``.
    prior : a fitted metric (stored as the prior).

    Returns
    -------
    list of int
        The scenes' ids.
    """
    with store.transaction():
        ids = [
            store.add_scene(s, source=s.source or source, label_group=s.relation) for s in scenes
        ]
        store.put_descriptors(ids, descriptors, preset, leaf)
        counts = store.label_counts(ids)
        store.add_metric(
            prior,
            prior=True,
            preset=preset,
            note="built-in prior (synthetic dataset)",
            training={"scenes": len(ids), "labels": counts["grouped_scenes"]},
        )
    return ids


def fit_prior(X: np.ndarray, Y: np.ndarray, kind: str = PRIOR_KIND, seed: int = 0) -> Any:
    """A metric of ``kind`` fitted on (X, Y), deterministically."""
    from teachbot.metrics import make_metric

    metric = make_metric(kind)
    if "random_state" in metric.get_params():
        metric.set_params(random_state=seed)
    return metric.fit(X, Y)


def build_default_database(path: Path, progress: Progress = None, seed: int = 0) -> None:
    """Write the default database to ``path`` (which must not exist)."""
    from teachbot.datasets import default_dataset

    _say(progress, "generating the synthetic household dataset")
    dataset = default_dataset(seed=seed)
    base = [i for i, held in enumerate(dataset.held_out) if not held]
    scenes = [dataset.scenes[i] for i in base]
    _say(progress, f"describing {len(scenes)} base scenes")
    X = np.asarray(dataset.descriptors(DEFAULT_PRESET), dtype=np.float64)[base]
    _say(progress, f"learning the LMNN prior on {len(scenes)} scenes")
    prior = fit_prior(X, relation_labels([s.relation for s in scenes]), seed=seed)
    _say(progress, "writing the database")
    with Store.create_empty(path) as store:
        populate(store, scenes, X, prior)
        # The start screen's demo sets come from the same dataset: made now, read at start.
        sets = demo_sets.from_dataset(dataset)
        demo_sets.write(store, demo_sets.fingerprint(seed=seed), sets)


@contextmanager
def _exclusive(lock_path: Path):
    handle = open(lock_path, "a+")  # held for the duration of the build
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        handle.close()


def ensure_default_database(
    path: Path, progress: Progress = None, builder: Callable[[Path, Progress], None] | None = None
) -> None:
    """Make sure ``path`` exists, building the default database there once if it does not.

    ``builder(path, progress)`` replaces `build_default_database` (tests use a small one).
    """
    builder = builder or build_default_database
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock_path = path.with_name(path.name + ".lock")
    with _exclusive(lock_path):
        if path.exists():  # built by another process while this one waited for the lock
            lock_path.unlink(missing_ok=True)  # (this process may have re-created it)
            return
        for stale in path.parent.glob(f".{path.name}.building-*"):
            stale.unlink(missing_ok=True)
        temporary = path.with_name(f".{path.name}.building-{os.getpid()}")
        _say(progress, f"creating the default database {path} (first use)")
        try:
            builder(temporary, progress)
            os.replace(temporary, path)
        except BaseException:
            # The lock file stays: a process waiting on it will build instead.
            for leftover in (temporary, *(Path(f"{temporary}{s}") for s in ("-wal", "-shm"))):
                leftover.unlink(missing_ok=True)
            raise
        # Safe to remove while still holding it: a waiter re-checks that the file exists.
        lock_path.unlink(missing_ok=True)


def build_default_on_server(connection: Any, location: ServerLocation, progress: Progress) -> None:
    """First use of an empty server database: build the default knowledge base into it.

    The default database is built as for a file (`build_default_database`, or
    `server.default_builder`) into a temporary SQLite file, then copied in verbatim with
    the schema in one transaction (`server.initialise`).  Of several clients starting at
    once, the others wait on the build lock and then find it built.  `teachbot.store` sets
    `Store.default_server_builder` to this.
    """
    from teachbot.store import server
    from teachbot.store.copying import copy_rows

    builder = server.default_builder or build_default_database

    def fill(target) -> None:
        _say(progress, f"creating the default database in {location} (first use)")
        with tempfile.TemporaryDirectory(prefix="teachbot-build-") as folder:
            built = Path(folder) / "default.sqlite"
            builder(built, progress)
            with Store.open(built, create=False) as source:
                copy_rows(source, target)

    try:
        server.initialise(connection, location, Store, fill)
    except server.NotEmpty:
        return
