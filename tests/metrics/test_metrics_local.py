"""Warm starts (``init``), the pull towards the prior (``prior_strength``) and local metrics."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from metric_synthetic import knn_success, similarity_from_labels
from scipy.optimize import approx_fprime
from test_metrics_learning import _objective

from teachbot.errors import InputError
from teachbot.metrics import GBLMNN, LMNN, Chi2LMNN, baseline
from teachbot.metrics.local import fit_local_metric


@pytest.fixture(scope="module")
def prior_and_local(histograms):
    """A prior on 180 scenes; a local problem of 24 further ones; 60 held-out scenes."""
    X, labels = histograms
    S = similarity_from_labels(labels)
    prior_idx, local_idx, test_idx = np.arange(180), np.arange(180, 204), np.arange(204, 240)
    return {
        "X": X,
        "S": S,
        "prior": (X[prior_idx], S[np.ix_(prior_idx, prior_idx)]),
        "local": (X[local_idx], S[np.ix_(local_idx, local_idx)]),
        "test": (X[test_idx], S[np.ix_(test_idx, local_idx)], S[np.ix_(test_idx, prior_idx)]),
    }


@pytest.mark.parametrize("metric_cls", [LMNN, Chi2LMNN])
def test_gradient_with_the_pull_matches_finite_differences(small, metric_cls):
    X, Y = small
    start = metric_cls().fit(X, Y)
    f, x0 = _objective(metric_cls, X, Y, init=start, prior_strength=5.0)
    x = np.abs(x0 + np.random.default_rng(4).normal(0, 0.05, x0.shape))
    analytic = f(x)[1]
    numeric = approx_fprime(x, lambda v: f(v)[0], 1e-7)
    assert np.abs(analytic - numeric).max() < 1e-3 * np.abs(analytic).max()


@pytest.mark.parametrize("metric_cls", [LMNN, Chi2LMNN])
def test_a_stronger_pull_keeps_the_map_nearer_the_start(prior_and_local, metric_cls):
    prior = metric_cls().fit(*prior_and_local["prior"])
    X, Y = prior_and_local["local"]
    moved = [
        np.linalg.norm(metric_cls(init=prior, prior_strength=s).fit(X, Y).L_ - prior.L_)
        for s in (0.0, 1.0, 10.0, 100.0)
    ]
    assert moved[0] > 0
    assert all(a > b for a, b in itertools.pairwise(moved)), moved


def test_init_is_where_the_fit_starts(small):
    X, Y = small
    prior = LMNN().fit(X, Y)
    once = LMNN(init=prior, max_iter=1, max_outer=1).fit(X, Y)
    fresh = LMNN(max_iter=1, max_outer=1).fit(X, Y)
    assert np.linalg.norm(once.L_ - prior.L_) < np.linalg.norm(fresh.L_ - prior.L_)
    assert once.get_params()["init"] is None  # never saved with the metric


@pytest.mark.parametrize(
    "metric",
    [
        LMNN(init=np.eye(5)),
        LMNN(prior_strength=-1.0),
        Chi2LMNN(init=np.eye(5)),
        Chi2LMNN(init=-np.eye(39)),
        GBLMNN(prior_strength="strong"),
    ],
    ids=["lmnn-shape", "lmnn-strength", "chi2-shape", "chi2-negative", "gb-strength"],
)
def test_bad_starts_raise_input_error(small, metric):
    with pytest.raises(InputError):
        metric.fit(*small)


def test_gb_lmnn_continues_boosting_from_its_init(prior_and_local):
    prior = GBLMNN(n_estimators=6).fit(*prior_and_local["prior"])
    X, Y = prior_and_local["local"]
    local = GBLMNN(n_estimators=3, min_samples_leaf=4, init=prior, prior_strength=10.0).fit(X, Y)
    assert local.trees_.count == prior.trees_.count + 3
    first = local.trees_.offsets[prior.trees_.count]
    np.testing.assert_array_equal(local.trees_.value[:first], prior.trees_.value)


def test_local_metric_of_a_baseline_is_the_baseline(prior_and_local):
    euclidean = baseline("euclidean")
    assert fit_local_metric(euclidean, *prior_and_local["local"]) is euclidean


@pytest.mark.parametrize("kind", [LMNN, Chi2LMNN, GBLMNN])
def test_local_metric_keeps_the_prior_kind_and_settings(prior_and_local, kind):
    prior = kind(k=2).fit(*prior_and_local["prior"])
    local = fit_local_metric(prior, *prior_and_local["local"])
    assert type(local) is kind and local is not prior
    assert local.get_params()["k"] == 2


def test_refined_prior_generalizes_better_than_a_fresh_small_fit(prior_and_local):
    """The reason for the pull: 24 scenes are too few for a free map (held-out 5-NN)."""
    prior = LMNN().fit(*prior_and_local["prior"])
    X, Y = prior_and_local["local"]
    X_test, similar_local, _ = prior_and_local["test"]
    fresh = knn_success(LMNN().fit(X, Y).pairwise(X_test, X), similar_local)
    refined = knn_success(fit_local_metric(prior, X, Y).pairwise(X_test, X), similar_local)
    assert refined > fresh, (refined, fresh)
