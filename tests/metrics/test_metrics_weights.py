"""Weighted labels: a pair's weight multiplies its terms in the LMNN loss (issue 16)."""

from __future__ import annotations

import numpy as np
import pytest
from metric_synthetic import make_histograms

from teachbot.errors import InputError
from teachbot.metrics import GBLMNN, LMNN, Chi2LMNN
from teachbot.metrics.labels import Labels


def _problem(seed: int = 0):
    X, classes = make_histograms(n=36, classes=3, seed=seed)
    rng = np.random.default_rng(seed)
    i, j = rng.integers(0, len(X), (2, 40))
    pairs = np.column_stack([i, j, (classes[i] == classes[j]).astype(int)])
    return X, classes, pairs


def test_weights_are_carried_by_create_subset_and_weigh():
    labels = Labels.create(5, None, [(0, 1, 1), (3, 2, 0), (4, 0, 0)], weights=[2.0, 3.0, 5.0])
    np.testing.assert_array_equal(labels.pair_weights([1, 2, 0, 1], [0, 3, 4, 2]), [2, 3, 5, 1])
    sub = labels.subset([2, 3, 0])
    np.testing.assert_array_equal(sub.pair_weights([0], [1]), [3.0])
    heavier = Labels.create(5, None, [(0, 1, 1), (3, 2, 0)]).weigh([2], 7.0)
    np.testing.assert_array_equal(heavier.pair_weights([0, 2], [1, 3]), [1.0, 7.0])
    assert not Labels.create(3, None, [(0, 1, 1)]).weighted and heavier.weighted
    with pytest.raises(InputError):
        Labels.create(3, None, [(0, 1, 1)], weights=[0.0])
    with pytest.raises(InputError):
        Labels.create(3, None, [(0, 1, 1)], weights=[1.0, 1.0])


@pytest.mark.parametrize(
    "make",
    [
        lambda: LMNN(k=3, max_iter=30, max_outer=2),
        lambda: LMNN(k=3, max_iter=30, max_outer=2, features="sqrt", prior_strength=1.0),
        lambda: Chi2LMNN(k=3, max_iter=20, max_outer=2),
        lambda: GBLMNN(k=3, lmnn_max_iter=20, n_estimators=5, random_state=0),
    ],
)
def test_weights_of_one_fit_exactly_what_no_weights_fit(make):
    X, classes, pairs = _problem()
    plain = Labels.create(len(X), classes, pairs)
    ones = Labels.create(len(X), classes, pairs, weights=np.ones(len(pairs)))
    assert ones.weighted
    a, b = make().fit(X, plain), make().fit(X, ones)
    np.testing.assert_array_equal(a.pairwise(X[:10], X), b.pairwise(X[:10], X))


def test_a_heavy_hard_negative_is_pushed_further_from_its_twin():
    """A scene almost equal to a class-0 member but labelled dissimilar to class 0 (a wrong
    placement next to a demo): with weight 20 the map separates the two three times as far
    (relative to class 0's spread) as with weight 1 (measured 2.19 against 0.62)."""
    X, classes, _ = _problem(1)
    members = np.flatnonzero(classes == 0)
    twin = 0.9 * X[members[0]] + 0.1 * X[np.flatnonzero(classes == 1)[0]]
    X = np.vstack([X, twin])
    n = len(X)
    rows = [(n - 1, m, 0) for m in members]

    def separation(weight: float) -> float:
        labels = Labels.create(n, np.r_[classes, -1], rows, weights=[weight] * len(rows))
        D = LMNN(k=3, max_iter=50, max_outer=3).fit(X, labels).pairwise(X, X)
        inside = D[np.ix_(members, members)][~np.eye(len(members), dtype=bool)]
        return float(D[n - 1, members[0]] / np.median(inside))

    assert separation(20.0) > 3.0 * separation(1.0)
