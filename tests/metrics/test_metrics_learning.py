"""Learning from incomplete similarity labels."""

from __future__ import annotations

import numpy as np
import pytest
from metric_synthetic import knn_success, similarity_from_labels
from scipy.optimize import approx_fprime

from teachbot.metrics import GBLMNN, LMNN, Chi2LMNN, baseline
from teachbot.metrics.labels import Labels
from teachbot.metrics.triplets import TripletSet, find_targets, impostor_triplets


def _with_missing(Y: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """Y with ``fraction`` of its off-diagonal pairs set to NaN (both (i, j) and (j, i))."""
    rng = np.random.default_rng(seed)
    upper = np.triu(rng.random(Y.shape) < fraction, k=1)
    out = Y.copy()
    out[upper | upper.T] = np.nan
    return out


@pytest.fixture(scope="module")
def split(histograms):
    X, labels = histograms
    train, test = np.arange(180), np.arange(180, 240)
    S = similarity_from_labels(labels)
    Y = _with_missing(S[np.ix_(train, train)], 0.30, seed=0)
    return X[train], Y, X[test], S[np.ix_(test, train)]


def test_missing_mask_is_symmetric_and_thirty_percent(split):
    _, Y, _, _ = split
    missing = np.isnan(Y)
    assert np.array_equal(missing, missing.T)
    off = ~np.eye(len(Y), dtype=bool)
    assert 0.27 < missing[off].mean() < 0.33


@pytest.mark.parametrize(
    "metric",
    [LMNN(), Chi2LMNN(), GBLMNN(n_estimators=20)],
    ids=["lmnn", "chi2-lmnn", "gb-lmnn"],
)
def test_learned_metrics_beat_euclidean_with_missing_labels(split, metric):
    X_train, Y, X_test, similar = split
    euclidean = knn_success(baseline("euclidean").pairwise(X_test, X_train), similar)
    learned = knn_success(metric.fit(X_train, Y).pairwise(X_test, X_train), similar)
    assert learned > euclidean + 0.05, (learned, euclidean)


def test_lmnn_lowers_its_loss(split):
    X_train, Y, _, _ = split
    one = LMNN(max_iter=1, max_outer=1).fit(X_train, Y)
    full = LMNN().fit(X_train, Y)
    assert full.loss_ < one.loss_


def test_missing_labels_are_neither_targets_nor_impostors():
    Y = np.array(
        [[1, 1, np.nan, 0], [1, 1, 0, np.nan], [np.nan, 0, 1, 1], [0, np.nan, 1, 1]], dtype=float
    )
    # points on a line: d(0, 2) = 1 is the nearest pair of 0, but its label is missing
    Z = np.array([[0.0], [1.5], [1.0], [2.5]])
    labels = Labels.from_dense(Y)
    targets = find_targets(Z, labels, k=2)
    pairs = set(zip(targets.i.tolist(), targets.j.tolist(), strict=True))
    assert pairs == {(0, 1), (1, 0), (2, 3), (3, 2)}  # only y = 1, never self
    reach = np.full(targets.count, 100.0)
    p, imp = impostor_triplets(Z, labels, targets, reach)
    triples = {(targets.i[a], targets.j[a], b) for a, b in zip(p, imp, strict=True)}
    assert triples == {(0, 1, 3), (1, 0, 2), (2, 3, 1), (3, 2, 0)}  # only y = 0


def _objective(metric_cls, X, Y, **params):
    """The optimiser's objective of the first round, captured from scipy.optimize.minimize."""
    import scipy.optimize

    import teachbot.metrics.chi2_lmnn as chi2_module
    import teachbot.metrics.lmnn as lmnn_module

    captured = {}

    def spy(fun, x0, args=(), **kwargs):
        captured["f"] = lambda x: fun(x, *args)
        captured["x0"] = x0
        return scipy.optimize.minimize(fun, x0, args=args, **kwargs)

    module = lmnn_module if metric_cls is LMNN else chi2_module
    original = module.minimize
    module.minimize = spy
    try:
        metric_cls(max_outer=1, max_iter=2, **params).fit(X, Y)
    finally:
        module.minimize = original
    return captured["f"], captured["x0"]


@pytest.mark.parametrize("metric_cls", [LMNN, Chi2LMNN])
def test_gradients_match_finite_differences(small, metric_cls):
    X, Y = small
    f, x0 = _objective(metric_cls, X, Y)
    rng = np.random.default_rng(2)
    x = np.abs(x0 + rng.normal(0, 0.05, x0.shape))
    analytic = f(x)[1]
    numeric = approx_fprime(x, lambda v: f(v)[0], 1e-7)
    scale = np.abs(analytic).max()
    assert np.abs(analytic - numeric).max() < 1e-3 * scale


def test_triplet_weights_reproduce_the_loss(small):
    X, Y = small
    D = ((X[:, None] - X[None]) ** 2).sum(-1)
    labels = Labels.from_dense(Y)
    targets = find_targets(X, labels, k=3)
    # every dissimilar example is a candidate: reach beyond the largest distance
    reach = np.full(targets.count, D.max() + 1.0)
    p, imp = impostor_triplets(X, labels, targets, reach, impostors=len(X))
    triplets = TripletSet(targets, p, imp, len(X))
    d_pairs = D[triplets.a, triplets.b]
    loss, weight, active = triplets.weights(d_pairs, 0.05, 2.0)
    # Brute force over every (i, j, l).
    brute = 0.0
    for i, j in zip(targets.i, targets.j, strict=True):
        brute += D[i, j]
        for other in np.nonzero(Y[i] == 0)[0]:
            brute += 2.0 * max(0.0, 0.05 + D[i, j] - D[i, other])
    assert loss == pytest.approx(brute)
    constant = 2.0 * 0.05 * active
    assert loss == pytest.approx(np.sum(weight * d_pairs) + constant)


def test_capped_impostors_are_the_nearest_dissimilar_ones(small):
    X, Y = small
    D = ((X[:, None] - X[None]) ** 2).sum(-1)
    labels = Labels.from_dense(Y)
    targets = find_targets(X, labels, k=1)
    reach = np.full(targets.count, D.max() + 1.0)
    p, imp = impostor_triplets(X, labels, targets, reach, impostors=4)
    for t in range(targets.count):
        i = targets.i[t]
        dissimilar = np.flatnonzero(Y[i] == 0)
        expected = set(dissimilar[np.argsort(D[i, dissimilar], kind="stable")[:4]].tolist())
        assert set(imp[p == t].tolist()) == expected


def test_gb_lmnn_trees_lower_the_training_loss(split):
    X_train, Y, _, _ = split
    none = GBLMNN(n_estimators=1).fit(X_train, Y)
    more = GBLMNN(n_estimators=15).fit(X_train, Y)
    assert more.trees_.count == 15
    assert more.loss_ < none.loss_
    np.testing.assert_array_equal(more.L_, none.L_)  # same linear start


def test_gb_lmnn_from_a_fitted_lmnn_is_the_same_metric(small):
    X, Y = small
    fresh = GBLMNN(n_estimators=5).fit(X, Y)
    started = GBLMNN(n_estimators=5, linear=LMNN().fit(X, Y)).fit(X, Y)
    np.testing.assert_array_equal(fresh.pairwise(X), started.pairwise(X))
    assert started.get_params()["linear"] is None  # never saved with the metric
