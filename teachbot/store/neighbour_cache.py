"""What a long-lived store keeps between neighbour queries of the teaching path.

Every demo of every session asks for its nearest scenes of D under the prior metric.  At a
lifetime's size (50,000 scenes) reading D's ids, its descriptors and mapping them through
the metric took 170–200 ms per demo, though between two demos nothing of it changes.  The
store therefore keeps

* D's scene ids, with the SQLite token that says whether anything was written since
  (`SceneIdsCache`), and
* per metric, D's rows prepared by it (`teachbot.metrics.Reference`), extended when D
  grew at its end (finished sessions add scenes with higher ids) and rebuilt otherwise
  (`ReferenceCache`).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET
from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF

#: Metrics whose prepared reference is kept at once (the prior, a local metric, a study's).
KEPT_METRICS = 4


class SceneIdsCache:
    """D's scene ids, valid while the database's change token stays the same."""

    def __init__(self) -> None:
        self._token: tuple[int, int] | None = None
        self._ids: list[int] = []

    def get(self, token: tuple[int, int] | None, read: Callable[[], list[int]]) -> list[int]:
        """The ids: kept ones when ``token`` (``None``: not cacheable) is unchanged."""
        if token is None:
            return read()
        if token != self._token:
            self._ids, self._token = read(), token
        return list(self._ids)


@dataclass
class _Entry:
    metric: Any
    ids: np.ndarray
    reference: Any


class ReferenceCache:
    """Per stored metric (its blob's digest), D prepared for `Metric.kneighbors`."""

    def __init__(self) -> None:
        self._entries: OrderedDict[tuple[str, str, float], _Entry] = OrderedDict()

    def reference(
        self,
        blob: bytes,
        load: Callable[[bytes], Any],
        scene_ids: Sequence[int],
        descriptors: Callable[[Sequence[int]], np.ndarray],
        preset: str,
        leaf: float,
    ) -> tuple[Any, Any]:
        """(metric, reference of ``scene_ids``'s descriptors) for the metric stored as ``blob``.

        ``load`` makes the metric from its blob, ``descriptors`` reads scenes' descriptors;
        both are called only for what is not kept already.
        """
        key = (hashlib.sha256(blob).hexdigest(), preset, float(leaf))
        ids = np.asarray(scene_ids, dtype=np.int64)
        entry = self._entries.get(key)
        if entry is not None:
            self._entries.move_to_end(key)
            kept = len(entry.ids)
            if kept == len(ids) and np.array_equal(entry.ids, ids):
                return entry.metric, entry.reference
            if 0 < kept < len(ids) and np.array_equal(ids[:kept], entry.ids):
                entry.reference = _extended(entry.reference, descriptors(ids[kept:].tolist()))
                entry.ids = ids
                return entry.metric, entry.reference
        metric = entry.metric if entry is not None else load(blob)
        reference = prepared_reference(metric, descriptors(ids.tolist()))
        self._entries[key] = _Entry(metric, ids, reference)
        while len(self._entries) > KEPT_METRICS:
            self._entries.popitem(last=False)
        return metric, reference


def prepared_reference(metric: Any, X: np.ndarray) -> Any:
    """``X`` prepared by ``metric`` for its ``kneighbors`` (as it is, for a metric that
    cannot prepare references)."""
    return metric.reference(X) if hasattr(metric, "reference") else X


def _extended(reference: Any, X_new: np.ndarray) -> Any:
    if isinstance(reference, np.ndarray):
        return np.concatenate([reference, X_new])
    return reference.extended(X_new)


class NeighbourQueries:
    """The neighbour queries of `teachbot.store.database.Store`, a mixin: the store supplies
    ``query``, ``descriptors``, ``connection``, ``is_server``, ``_lock``, ``_depth``,
    ``_references`` and ``_load_metric_blob``."""

    def _change_token(self) -> tuple[int, int] | None:
        """Changes when anything is written to the file, by this connection or another
        (``None`` where that cannot be told cheaply: a server, an open transaction)."""
        if self.is_server or self._depth:
            return None
        with self._lock:
            version = self.connection.execute("PRAGMA data_version").fetchone()[0]
            return version, self.connection.total_changes

    def nearest_scenes(
        self,
        metric_id: int,
        X: np.ndarray,
        scene_ids: Sequence[int],
        k: int,
        preset: str = DEFAULT_PRESET,
        leaf: float = DEFAULT_LEAF,
        exclude: Iterable[int] = (),
    ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest of ``scene_ids`` to each row of ``X`` under the stored metric.

        ``exclude``: scenes never returned.  Returns (distances, scene ids), (len X, k′)
        arrays nearest first, k′ = ``k`` or fewer when fewer scenes are left.  A long-lived
        store keeps ``scene_ids`` prepared by the metric, so the next query (the next demo,
        the next session over a grown D) maps only what is new.
        """
        rows = self.query("SELECT blob FROM metrics WHERE id = ?", (metric_id,))
        if not rows:
            raise InputError(f"no metric with id {metric_id}")
        ids = np.asarray(scene_ids, dtype=np.int64)
        skip = np.isin(ids, np.fromiter(exclude, dtype=np.int64))
        k = min(k, len(ids) - int(np.count_nonzero(skip)))
        if k < 1:
            return np.zeros((len(X), 0)), np.zeros((len(X), 0), dtype=np.int64)

        def read(wanted: Sequence[int]) -> np.ndarray:
            return self.descriptors(wanted, preset, leaf)

        if self._depth:  # D may yet roll back: prepare it for this query only
            metric = self._load_metric_blob(bytes(rows[0][0]))
            reference = prepared_reference(metric, read(ids.tolist()))
        else:
            metric, reference = self._references.reference(
                bytes(rows[0][0]), self._load_metric_blob, ids.tolist(), read, preset, leaf
            )
        distances, indices = metric.kneighbors(X, reference, k + int(np.count_nonzero(skip)))
        keep = ~skip[indices]
        order = np.argsort(~keep, axis=1, kind="stable")[:, :k]  # kept ones first, in order
        return np.take_along_axis(distances, order, axis=1), ids[
            np.take_along_axis(indices, order, axis=1)
        ]
