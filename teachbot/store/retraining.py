"""Re-learning the prior metric from everything in the database (``teachbot retrain``).

The training set is the database D (base scenes and the demos of finished sessions) with
its Y (dataset, teacher and implied labels, `Store.similarity`).  Before storing a new
prior, both the current prior and a metric of the new kind fitted on 75 % of D are scored
by 5-NN success on the other 25 % (paper §7.A: a test scene is a success when at least 3 of
its 5 nearest training scenes are similar to it); the stored prior is then fitted on all of
D.  The current prior may have seen the test scenes when it was trained, so "before" can
be optimistic; "after" never has.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from teachbot.errors import InputError
from teachbot.store.database import Store, holding

RETRAIN_METHODS = ("lmnn", "chi2-lmnn", "gb-lmnn")
K_NEIGHBOURS = 5
K_SIMILAR = 3
TEST_FRACTION = 0.25


def _make_metric(kind: str) -> Any:
    """A new, unfitted metric; a module-level hook so tests can stand in."""
    from teachbot.metrics import make_metric

    return make_metric(kind)


def similar_matrix(Y: np.ndarray, relations: list[str | None]) -> np.ndarray:
    """Y with missing labels filled from relation names (equal names → similar)."""
    names = np.array([r if r is not None else "\0" for r in relations], dtype=object)
    same = (names[:, None] == names[None, :]) & (names[:, None] != "\0")
    return np.where(np.isnan(Y), same, Y == 1)


def knn_success(
    metric: Any,
    X_train: np.ndarray,
    X_test: np.ndarray,
    similar: np.ndarray,
    k: int = K_NEIGHBOURS,
    needed: int = K_SIMILAR,
) -> float:
    """Fraction of test scenes with at least ``needed`` similar scenes among their ``k`` nearest.

    ``similar[t, n]`` says whether test scene t and training scene n are similar.
    """
    k = min(k, len(X_train))
    _, indices = metric.kneighbors(X_test, X_train, k)
    hits = np.take_along_axis(similar, indices, axis=1).sum(axis=1)
    return float(np.mean(hits >= min(needed, k)))


def training_set(store: Store, preset: str) -> tuple[list[int], np.ndarray, np.ndarray]:
    """(ids, X, Y) of the database D."""
    ids = store.scene_ids(in_database=True)
    return ids, store.descriptors(ids, preset), store.similarity(ids)


def database_counts(store: Store) -> dict[str, Any]:
    """How big D and Y are now."""
    ids = store.scene_ids(in_database=True)
    by_source = dict(store.query("SELECT source, COUNT(*) FROM labels GROUP BY source"))
    finished = store.query("SELECT COUNT(*) FROM sessions WHERE status = 'finished'")[0][0]
    return {
        "scenes": len(ids),
        "labels": int(sum(by_source.values())),
        "labels_by_source": by_source,
        "finished_sessions": finished,
    }


@holding("retrain")  # two retrains at once would store two new priors
def retrain(
    store: Store,
    method: str = "lmnn",
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Fit a new prior of kind ``method`` on D and Y, score it, and store it as the prior.

    Returns
    -------
    dict
        The report printed by ``teachbot retrain --json``.
    """
    if method not in RETRAIN_METHODS:
        raise InputError(f"unknown method '{method}' (choose from {', '.join(RETRAIN_METHODS)})")

    def say(message: str) -> None:
        if progress is not None:
            progress(message)

    previous_id, previous = store.prior_metric()
    previous_info = store.metric_info(previous_id)
    preset = previous_info.preset
    ids, X, Y = training_set(store, preset)
    if len(ids) < 2 * K_NEIGHBOURS:
        raise InputError(f"the database holds {len(ids)} scenes: too few to retrain")
    counts = database_counts(store)
    similar = similar_matrix(Y, store.scene_relations(ids))

    order = np.random.default_rng(seed).permutation(len(ids))
    test_count = max(1, round(TEST_FRACTION * len(ids)))
    test, train = np.sort(order[:test_count]), np.sort(order[test_count:])
    before = knn_success(previous, X[train], X[test], similar[np.ix_(test, train)])
    say(f"fitting {method} on {len(train)} of {len(ids)} scenes to score it")
    trial = _make_metric(method).fit(X[train], Y[np.ix_(train, train)])
    after = knn_success(trial, X[train], X[test], similar[np.ix_(test, train)])
    say(f"fitting the new {method} prior on all {len(ids)} scenes")
    prior = _make_metric(method).fit(X, Y)
    training = {"scenes": counts["scenes"], "labels": counts["labels"]}
    prior_id = store.add_metric(
        prior,
        prior=True,
        preset=preset,
        note=f"retrained from {counts['scenes']} scenes and {counts['labels']} labels",
        training=training,
    )
    sample = X[: min(len(X), 20)]
    changed = previous.name != prior.name or not np.allclose(
        previous.pairwise(sample), prior.pairwise(sample)
    )
    earlier = previous_info.training or {}
    return {
        "method": method,
        "previous_prior": _describe(previous_info),
        "prior": _describe(store.metric_info(prior_id)),
        "prior_changed": bool(changed),
        "database": counts,
        "grew": {
            key: counts[key] - earlier[key] if key in earlier else None
            for key in ("scenes", "labels")
        },
        "split": {"seed": seed, "train": len(train), "test": len(test), "k": K_NEIGHBOURS},
        "knn_success": {"before": before, "after": after},
    }


def _describe(info) -> dict[str, Any]:
    return {
        "id": info.id,
        "kind": info.kind,
        "created": info.created,
        "note": info.note,
        "training": info.training,
    }
