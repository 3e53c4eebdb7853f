"""The paper's nearest-neighbour experiment (§7.C, Table I).

For every split, each metric is fitted on the training scenes only (Y: the similarity
labels among them) and every test scene retrieves its k nearest training scenes; the test
scene is a success when at least ⌊k/2⌋ + 1 of them (3 of 5) are similar to it.  The result
per metric is the mean and standard deviation of the success rate over the splits, and the
mean fit time.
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

    def best(self) -> MethodResult:
        return max(self.methods, key=lambda m: m.mean)

    def to_json(self) -> dict[str, Any]:
        return {"k": self.k, "splits": self.splits, "methods": [m.to_json() for m in self.methods]}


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
    """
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
        if len(train) < k or len(test) == 0:
            raise InputError(f"split {number} has too few scenes for k = {k}")
        Y = similarity[np.ix_(train, train)]
        similar = similarity[np.ix_(test, train)]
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
            result.scores.append(success_rate(metric.pairwise(X[test], X[train]), similar, k))
            done += 1
            if progress is not None:
                progress(done, total, f"split {number + 1}/{len(splits)}: {result.name}")
    return KnnResult(k=k, splits=len(splits), methods=results)


def _same_linear_start(lmnn: Any, gb: Any) -> bool:
    """Whether GB-LMNN would fit exactly this LMNN as its starting map."""
    a, b = lmnn.get_params(), gb.get_params()
    return (
        all(a[key] == b[key] for key in ("k", "margin", "push_weight", "blocks", "impostors"))
        and a["max_iter"] == b["lmnn_max_iter"]
        and all(
            a[key] == type(lmnn)().get_params()[key]
            for key in ("max_outer", "slack", "batch", "batch_rounds")
        )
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
