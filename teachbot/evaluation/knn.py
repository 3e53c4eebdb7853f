"""The paper's nearest-neighbour experiment (§7.C, Table I), and its new-objects variant.

For every split, each metric is fitted on the training scenes only (Y: the similarity
labels among them) and every test scene retrieves its k nearest training scenes; the test
scene is a success when at least ⌊k/2⌋ + 1 of them (3 of 5) are similar to it.  The result
per metric is the mean and standard deviation of the success rate over the splits, and the
mean fit time.

The new-objects protocol (`object_partitions`) asks whether a metric carries over to
objects it never saw: a partition splits the object models in two at random, the metric is
fitted on the scenes whose two models are both in one half, and each scene whose two
models are both in the other half retrieves its k nearest among those scenes (itself
excluded).  A metric that learned the objects rather than the relations fails it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teachbot.errors import InputError
from teachbot.metrics import DISPLAY_NAMES, LEARNED, METRIC_NAMES, make_metric

# Defaults of the learned metrics in this experiment, tuned on the synthetic dataset's
# splits (see README "eval knn"); every other parameter is the class default.
DEFAULT_PARAMS: dict[str, dict[str, Any]] = {
    "lmnn": {},
    "chi2-lmnn": {},
    "gb-lmnn": {},
}

Progress = Callable[[int, int, str], None]


@dataclass
class MethodResult:
    """Success rates of one metric over the splits."""

    kind: str
    scores: list[float] = field(default_factory=list)
    fit_seconds: list[float] = field(default_factory=list)

    @property
    def name(self) -> str:
        return DISPLAY_NAMES[self.kind]

    @property
    def mean(self) -> float:
        return float(np.mean(self.scores))

    @property
    def std(self) -> float:
        """Population standard deviation over the splits."""
        return float(np.std(self.scores))

    @property
    def learned(self) -> bool:
        return self.kind in LEARNED

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "mean": self.mean, "std": self.std}
        if self.learned:
            out["fit_seconds"] = float(np.mean(self.fit_seconds))
        return out


@dataclass
class KnnResult:
    k: int
    splits: int
    methods: list[MethodResult]
    protocol: str = "random"

    def best(self) -> MethodResult:
        return max(self.methods, key=lambda m: m.mean)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"k": self.k, "splits": self.splits}
        if self.protocol != "random":
            out["protocol"] = self.protocol
            out["partitions"] = self.splits
        out["methods"] = [m.to_json() for m in self.methods]
        return out


def success_rate(distances: np.ndarray, similar: np.ndarray, k: int = 5) -> float:
    """Fraction of queries (rows) with at least ⌊k/2⌋ + 1 similar among the k nearest.

    Parameters
    ----------
    distances : (n_test, n_train) array
    similar : (n_test, n_train) array, 1 where similar (0 or NaN otherwise)
    """
    nearest = np.argsort(distances, axis=1, kind="stable")[:, :k]
    hits = (np.take_along_axis(similar, nearest, axis=1) == 1).sum(axis=1)
    return float(np.mean(hits >= k // 2 + 1))


def knn_experiment(
    X: np.ndarray,
    similarity: np.ndarray,
    splits: Sequence[tuple[np.ndarray, np.ndarray]],
    methods: Sequence[str] = METRIC_NAMES,
    k: int = 5,
    params: dict[str, dict[str, Any]] | None = None,
    progress: Progress | None = None,
    retrieve_from: str = "train",
) -> KnnResult:
    """Table I: every method on every split.

    Parameters
    ----------
    X : (N, K) descriptors of all scenes
    similarity : (N, N) labels, 1 / 0 / NaN
    splits : (train indices, test indices) per split
    methods : metric kinds (`teachbot.metrics.METRIC_NAMES`)
    k : neighbours retrieved per test scene
    params : per-kind parameters overriding `DEFAULT_PARAMS`
    progress : called as ``progress(done, total, label)`` after each fit
    retrieve_from : ``"train"``: each test scene's neighbours are training scenes (Table I);
        ``"test"``: they are the other test scenes (the new-objects protocol)
    """
    if retrieve_from not in ("train", "test"):
        raise InputError(f"retrieve_from must be 'train' or 'test', got {retrieve_from!r}")
    if not splits:
        raise InputError("the dataset has no train/test splits")
    unknown = [m for m in methods if m not in METRIC_NAMES]
    if unknown:
        raise InputError(f"unknown methods {unknown} (known: {', '.join(METRIC_NAMES)})")
    settings = {kind: dict(DEFAULT_PARAMS.get(kind, {})) for kind in methods}
    for kind, extra in (params or {}).items():
        settings.setdefault(kind, {}).update(extra)
    results = [MethodResult(kind) for kind in methods]
    total, done = len(splits) * len(methods), 0
    for number, (train, test) in enumerate(splits):
        train, test = np.asarray(train), np.asarray(test)
        pool = train if retrieve_from == "train" else test
        if len(train) < k or len(test) == 0 or len(pool) - (pool is test) < k:
            raise InputError(f"split {number} has too few scenes for k = {k}")
        Y = similarity[np.ix_(train, train)]
        similar = similarity[np.ix_(test, pool)]
        fitted: dict[str, tuple[Any, float]] = {}
        for result in results:
            metric = make_metric(result.kind, **settings[result.kind])
            # GB-LMNN starts from LMNN: reuse this split's LMNN when it is the same one, and
            # count its fit time in GB-LMNN's.
            extra = 0.0
            if result.kind == "gb-lmnn" and "lmnn" in fitted:
                linear, seconds = fitted["lmnn"]
                if _same_linear_start(linear, metric):
                    metric.set_params(linear=linear)
                    extra = seconds
            start = time.perf_counter()
            metric.fit(X[train], Y)
            seconds = time.perf_counter() - start
            fitted[result.kind] = (metric, seconds)
            result.fit_seconds.append(seconds + extra)
            distances = np.array(metric.pairwise(X[test], X[pool]), dtype=float)
            if pool is test:
                np.fill_diagonal(distances, np.inf)  # a scene is not its own neighbour
            result.scores.append(success_rate(distances, similar, k))
            done += 1
            if progress is not None:
                progress(done, total, f"split {number + 1}/{len(splits)}: {result.name}")
    protocol = "random" if retrieve_from == "train" else "new-objects"
    return KnnResult(k=k, splits=len(splits), methods=results, protocol=protocol)


def _same_linear_start(lmnn: Any, gb: Any) -> bool:
    """Whether GB-LMNN would fit exactly this LMNN as its starting map."""
    a, b = lmnn.get_params(), gb.get_params()
    defaults = type(lmnn)().get_params()
    return (
        all(
            a[key] == b[key]
            for key in ("k", "margin", "push_weight", "blocks", "impostors", "features")
        )
        and a["max_iter"] == b["lmnn_max_iter"]
        and a.get("prior_strength", 0.0) == b.get("lmnn_prior_strength", 0.0)
        and all(a[key] == defaults[key] for key in ("max_outer", "slack", "batch", "batch_rounds"))
    )


def dataset_splits(dataset: Any, count: int | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The dataset's (train, test) splits as index arrays into ``dataset.scenes``."""
    index = {scene.name: i for i, scene in enumerate(dataset.scenes)}
    splits = []
    for train, test in list(dataset.splits)[: count if count is not None else None]:
        try:
            splits.append((np.array([index[n] for n in train]), np.array([index[n] for n in test])))
        except KeyError as exc:
            raise InputError(f"split names an unknown scene {exc}") from None
    return splits


def scene_models(dataset: Any) -> list[tuple[str, str]]:
    """The (reference, object) model family of every scene of ``dataset``.

    A family is the model a scene's object is an instance of (`datasets.objects.model_family`:
    ``builtin:cup@…`` and ``builtin:cup`` are both ``cup``); a mesh file is its own family.
    """
    from teachbot.datasets.objects import model_family

    return [
        (model_family(scene.reference.model), model_family(scene.object.model))
        for scene in dataset.scenes
    ]


def object_partitions(
    models: Sequence[tuple[str, str]], count: int = 15, seed: int = 0, k: int = 5
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Object-disjoint (train, test) partitions of scenes.

    Partition ``p`` shuffles the distinct models with ``numpy.random.default_rng([seed, p])``
    and gives the first half to training: the training scenes are those whose reference and
    object are both in that half, the test scenes those whose two models are both in the
    other half; scenes that mix the halves are left out.

    Parameters
    ----------
    models : (reference model, object model) per scene (`scene_models`)
    count : number of partitions
    seed : seed of the partitions (validation partitions use a seed of their own)
    k : neighbours retrieved; each side needs more than k scenes

    Returns
    -------
    list of (train indices, test indices)

    Raises
    ------
    InputError
        Fewer than four models, or a partition leaves too few scenes on a side.
    """
    if count < 1:
        raise InputError(f"partitions must be at least 1, got {count}")
    names = sorted({name for pair in models for name in pair})
    if len(names) < 4:
        raise InputError(
            f"the new-objects protocol needs at least 4 object models, got {len(names)}"
        )
    index = {name: i for i, name in enumerate(names)}
    pairs = np.array([(index[a], index[b]) for a, b in models], dtype=int).reshape(-1, 2)
    partitions = []
    for number in range(count):
        order = np.random.default_rng([seed, number]).permutation(len(names))
        first = np.zeros(len(names), dtype=bool)
        first[order[: len(names) // 2]] = True
        side = first[pairs]
        train = np.flatnonzero(side.all(axis=1))
        test = np.flatnonzero((~side).all(axis=1))
        if len(train) <= k or len(test) <= k:
            raise InputError(
                f"partition {number + 1} leaves {len(train)} training and {len(test)} test "
                f"scenes: too few for k = {k} (the dataset needs more scenes or more objects)"
            )
        partitions.append((train, test))
    return partitions
