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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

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
