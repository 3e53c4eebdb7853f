"""Re-learning the prior metric from everything labelled (``teachbot retrain``), doing no harm.

The labelled set is every scene of the database D (base scenes and the demos of finished
sessions) that carries a label: a label group or an explicit (teacher / implied) pair.
Labels stay sparse (`Store.labels`), so this works at a lifetime's size.  The set is split
at random (seeded) into a training part (75 %) and a held-out part (25 %); a metric of the
new kind is fitted on the training part, and it and the current prior are scored by 5-NN
success on the held-out part (paper §7.A: a held-out scene is a success when at least 3 of
its 5 nearest training scenes are similar to it).  The better one stays the prior — the
new metric only when it scores strictly higher, or with ``force``.  The split only decides:
a new prior that is kept is then fitted again on every labelled scene, so that no teacher
answer or scored placement is left out of it (the held-out figure is that of the same kind
and settings fitted on 75 %).  The current prior may have been trained on the held-out
scenes, so its figure can be optimistic, which only makes keeping it the cautious choice.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from teachbot.descriptor import PRESETS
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


def knn_success(
    metric: Any,
    X_train: np.ndarray,
    X_test: np.ndarray,
    similar: Callable[[np.ndarray, np.ndarray], np.ndarray],
    k: int = K_NEIGHBOURS,
    needed: int = K_SIMILAR,
) -> float:
    """Fraction of test scenes with at least ``needed`` similar scenes among their ``k`` nearest.

    ``similar(t, n)``: for arrays of test and training positions, whether each pair is
    similar (bool array).
    """
    k = min(k, len(X_train))
    _, indices = metric.kneighbors(X_test, X_train, k)
    rows = np.repeat(np.arange(len(X_test)), k)
    hits = similar(rows, indices.ravel()).reshape(indices.shape).sum(axis=1)
    return float(np.mean(hits >= min(needed, k)))


def _similar(labels: Any, relations: list[str | None]) -> Callable[[np.ndarray, np.ndarray], Any]:
    """Similarity of labelled scenes a, b: their label, else equal relation names."""
    names = np.array([r if r is not None else "\0" for r in relations], dtype=object)

    def similar(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        y = labels.lookup(a, b)
        same = (names[a] == names[b]) & (names[a] != "\0")
        return np.where(np.isnan(y), same, y == 1)

    return similar


#: ``weigh(store, ids, labels)``: the labels of scenes ``ids`` with weights on some pairs.
Weigh = Callable[[Store, list[int], Any], Any]


def labelled_set(
    store: Store, preset: str, weigh: Weigh | None = None
) -> tuple[list[int], np.ndarray, Any]:
    """(ids, X, labels) of the labelled scenes of D; labels numbered like ``ids``,
    weighted by ``weigh`` when given."""
    ids = store.scene_ids(in_database=True)
    labels = store.labels(ids)
    if weigh is not None:
        labels = weigh(store, ids, labels)
    keep = np.flatnonzero(labels.labelled())
    ids = [ids[t] for t in keep]
    return ids, store.descriptors(ids, preset), labels.subset(keep)


def _counts(labels: Any, sources: dict[str, int]) -> dict[str, Any]:
    grouped = labels.groups >= 0
    return {
        "scenes": int(labels.n),
        "labels": int(grouped.sum()) + labels.pair_count,
        "grouped_scenes": int(grouped.sum()),
        "groups": len(np.unique(labels.groups[grouped])),
        "pairs": labels.pair_count,
        "pairs_by_source": sources,
    }


@holding("retrain")  # two retrains at once would store two new priors
def retrain(
    store: Store,
    method: str = "lmnn",
    seed: int = 0,
    force: bool = False,
    progress: Callable[[str], None] | None = None,
    weigh: Weigh | None = None,
    preset: str | None = None,
) -> dict[str, Any]:
    """Fit a new prior of kind ``method`` on the labelled scenes; keep it if it scores better.

    Parameters
    ----------
    force : bool
        Make the new metric the prior even when it scores worse.
    weigh : callable, optional
        Weights on some label pairs in the fit (`teachbot.placements.weigh_placements`).
    preset : str, optional
        The new prior's descriptor preset [default: the current prior's]; each metric is
        scored on its own descriptors of the same scenes.

    Returns
    -------
    dict
        The report printed by ``teachbot retrain --json``: both held-out figures, which
        prior was ``kept`` (``"old"`` or ``"new"``), and the counts the new metric was
        trained on.
    """
    if method not in RETRAIN_METHODS:
        raise InputError(f"unknown method '{method}' (choose from {', '.join(RETRAIN_METHODS)})")
    if preset is not None and preset not in PRESETS:
        raise InputError(f"unknown descriptor preset '{preset}' (known: {', '.join(PRESETS)})")

    say = progress if progress is not None else (lambda message: None)
    previous_id, previous = store.prior_metric()
    previous_info = store.metric_info(previous_id)
    new_preset = preset or previous_info.preset
    ids, X_previous, X, labels = _labelled_for(store, previous_info.preset, new_preset, weigh, say)
    test, train = _split(len(ids), seed)
    held_out = _held_out_similarity(store, ids, labels, test, train)
    say(f"scoring the current prior on {len(test)} held-out scenes")
    before = knn_success(previous, X_previous[train], X_previous[test], held_out)
    say(f"fitting {method} on {len(train)} of {len(ids)} labelled scenes")
    trial = _make_metric(method).fit(X[train], labels.subset(train))
    after = knn_success(trial, X[train], X[test], held_out)
    kept = "new" if force or after > before else "old"
    # The held-out split only chooses between the two; a kept new prior then learns from every
    # labelled scene, so that no teacher answer or scored placement is left out of it.
    trained_on = _counts(labels, store.label_counts(list(ids))["pairs_by_source"])
    report: dict[str, Any] = {
        "method": method,
        "kept": kept,
        "forced": bool(force),
        "previous_prior": _describe(previous_info),
        "knn_success": {"before": before, "after": after},
        "split": {"seed": seed, "train": len(train), "test": len(test), "k": K_NEIGHBOURS},
        "trained_on": trained_on,
        "database": {
            "scenes": len(store.scene_ids(in_database=True)),
            "labelled_scenes": len(ids),
        },
    }
    report["grew"] = _growth(trained_on, previous_info.training or {})
    if kept == "old":
        say(f"kept the current prior: held-out 5-NN success {before:.1%} ≥ new {after:.1%}")
        report["prior"] = report["previous_prior"]
        report["prior_changed"] = False
        return report
    say(f"fitting {method} on all {len(ids)} labelled scenes")
    final = _make_metric(method).fit(X, labels)
    prior_id = store.add_metric(
        final,
        prior=True,
        preset=new_preset,
        note=_note(trained_on, before, after, force),
        training={"scenes": trained_on["scenes"], "labels": trained_on["labels"]},
    )
    report["prior"] = _describe(store.metric_info(prior_id))
    report["prior_changed"] = new_preset != previous_info.preset or _changed(previous, final, X)
    return report


def _labelled_for(
    store: Store, previous: str, new: str, weigh: Weigh | None, say: Callable[[str], None]
) -> tuple[list[int], np.ndarray, np.ndarray, Any]:
    """(ids, X under the ``previous`` preset, X under the ``new`` one, labels) of D's
    labelled scenes; at least enough of them to retrain."""
    say("reading the labelled scenes")
    ids, X_previous, labels = labelled_set(store, previous, weigh)
    if len(ids) < 2 * K_NEIGHBOURS:
        raise InputError(f"the database holds {len(ids)} labelled scenes: too few to retrain")
    if new == previous:
        return ids, X_previous, X_previous, labels
    say(f"describing {len(ids)} labelled scenes with the {new} descriptor")
    return ids, X_previous, store.descriptors(ids, new), labels


def _split(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(test, train) positions of ``count`` labelled scenes: a seeded `TEST_FRACTION` split."""
    order = np.random.default_rng(seed).permutation(count)
    test_count = max(1, round(TEST_FRACTION * count))
    return np.sort(order[:test_count]), np.sort(order[test_count:])


def _held_out_similarity(
    store: Store, ids: list[int], labels: Any, test: np.ndarray, train: np.ndarray
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``similar(a, b)`` of held-out row a (of ``test``) and training row b (of ``train``)."""
    relations = store.scene_relations(ids)
    both = np.concatenate([test, train])
    similar = _similar(labels.subset(both), [relations[t] for t in both])

    def held_out(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # test row a, train row b
        return similar(a, b + len(test))

    return held_out


def _growth(trained_on: dict[str, Any], earlier: dict[str, Any]) -> dict[str, int | None]:
    """How many more scenes and labels than the previous prior was trained on (if known)."""
    return {
        key: trained_on[key] - earlier[key] if key in earlier else None
        for key in ("scenes", "labels")
    }


def _note(trained_on: dict[str, Any], before: float, after: float, force: bool) -> str:
    return (
        f"retrained from {trained_on['scenes']} scenes and {trained_on['labels']} labels"
        f"; held-out 5-NN {after:.3f} (previous {before:.3f})"
        + ("; forced" if force and after <= before else "")
    )


def _changed(previous: Any, final: Any, X: np.ndarray) -> bool:
    """Whether the new prior is another kind, or measures the first scenes differently."""
    sample = X[: min(len(X), 20)]
    return bool(
        previous.name != final.name
        or not np.allclose(previous.pairwise(sample), final.pairwise(sample))
    )


def _describe(info) -> dict[str, Any]:
    return {
        "id": info.id,
        "kind": info.kind,
        "created": info.created,
        "note": info.note,
        "training": info.training,
        "preset": info.preset,
    }
