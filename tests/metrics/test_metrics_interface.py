"""Interface conventions and the baseline formulas."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import jensenshannon
from scipy.stats import entropy
from sklearn.tree import DecisionTreeRegressor

from teachbot.errors import InputError
from teachbot.metrics import (
    DISPLAY_NAMES,
    LEARNED,
    METRIC_NAMES,
    Chi2LMNN,
    baseline,
    make_metric,
)
from teachbot.metrics.baselines import EPS
from teachbot.metrics.trees import TreeEnsemble

BLOCKS = [slice(0, 18), slice(18, 36), slice(36, 39)]


@pytest.mark.parametrize("name", METRIC_NAMES)
def test_fit_returns_self_and_pairwise_shape(name, small):
    X, Y = small
    metric = make_metric(name)
    assert metric.fit(X, Y) is metric
    assert metric.name == name
    assert metric.block_sizes == (18, 18, 3)
    D = metric.pairwise(X[:7], X[7:20])
    assert D.shape == (7, 13)
    assert np.all(np.isfinite(D)) and np.all(D >= 0)


@pytest.mark.parametrize("name", [n for n in METRIC_NAMES if n != "kl"])
def test_pairwise_symmetric_zero_diagonal(name, small):
    X, Y = small
    D = make_metric(name).fit(X, Y).pairwise(X)
    np.testing.assert_allclose(D, D.T, atol=1e-12)
    np.testing.assert_array_equal(np.diag(D), 0.0)
    off = D[~np.eye(len(X), dtype=bool)]
    assert off.min() > 0  # distinct descriptors are apart


def test_kl_is_directed_with_zero_diagonal(small):
    X, _ = small
    D = baseline("kl").pairwise(X)
    assert np.allclose(np.diag(D), 0.0, atol=1e-12)
    assert not np.allclose(D, D.T)


@pytest.mark.parametrize("name", sorted(LEARNED))
def test_transform_shape_and_unfitted(name, small):
    X, Y = small
    metric = make_metric(name)
    with pytest.raises(RuntimeError):
        metric.pairwise(X)
    metric.fit(X, Y)
    Z = metric.transform(X[:5])
    assert Z.shape[0] == 5 and Z.shape[1] <= X.shape[1]
    # Distances are those of the mapped space.
    D = metric.pairwise(X[:5], X[5:9])
    if name == "chi2-lmnn":
        expected = baseline("chi2").pairwise(Z, metric.transform(X[5:9]))
    else:
        expected = np.linalg.norm(Z[:, None] - metric.transform(X[5:9])[None], axis=2)
    np.testing.assert_allclose(D, expected, atol=1e-9)
    with pytest.raises(InputError):
        metric.transform(X[:, :20])


def test_kneighbors_order_and_exclude_self(small):
    X, Y = small
    metric = make_metric("lmnn").fit(X, Y)
    dist, idx = metric.kneighbors(X, X, k=4, exclude_self=True)
    assert dist.shape == idx.shape == (len(X), 4)
    assert not np.any(idx == np.arange(len(X))[:, None])
    assert np.all(np.diff(dist, axis=1) >= 0)
    full = metric.pairwise(X)
    np.fill_diagonal(full, np.inf)
    np.testing.assert_allclose(dist, np.sort(full, axis=1)[:, :4])
    _, i0 = metric.kneighbors(X, X, k=1)
    np.testing.assert_array_equal(i0[:, 0], np.arange(len(X)))
    with pytest.raises(InputError):
        metric.kneighbors(X, X, k=len(X), exclude_self=True)


def test_bad_inputs_raise_input_error(small):
    X, Y = small
    with pytest.raises(InputError):
        make_metric("cosine")
    bad = Y.copy()
    bad[0, 1] = 0.5
    with pytest.raises(InputError):
        make_metric("lmnn").fit(X, bad)
    with pytest.raises(InputError):
        make_metric("lmnn").fit(X, Y[:-1, :-1])
    with pytest.raises(InputError):
        make_metric("lmnn", k=0).fit(X, Y)
    with pytest.raises(InputError):
        make_metric("gb-lmnn", learning_rate=-1.0).fit(X, Y)
    with pytest.raises(InputError):
        make_metric("chi2", blocks=[10, 10]).fit(X)
    nan_x = X.copy()
    nan_x[0, 0] = np.nan
    with pytest.raises(InputError):
        make_metric("euclidean").pairwise(nan_x)


def test_display_names_cover_all():
    assert list(DISPLAY_NAMES) == list(METRIC_NAMES)
    assert DISPLAY_NAMES["gb-lmnn"] == "GB-LMNN"


def _smooth(h):
    h = h + EPS
    return h / h.sum()


def test_baselines_match_direct_formulas(small):
    X, _ = small
    a, b = X[0], X[1]
    chi2 = 0.5 * sum((x - y) ** 2 / (x + y) for x, y in zip(a, b, strict=True) if x + y > 0)
    kl = sum(entropy(_smooth(a[s]), _smooth(b[s])) for s in BLOCKS)
    js = sum(jensenshannon(_smooth(a[s]), _smooth(b[s])) ** 2 for s in BLOCKS)
    corr = sum(1 - np.corrcoef(a[s], b[s])[0, 1] for s in BLOCKS)
    bhat = 0.0
    for s in BLOCKS:
        n = len(a[s])
        bc = np.sum(np.sqrt(a[s] * b[s])) / np.sqrt(a[s].mean() * b[s].mean() * n * n)
        bhat += np.sqrt(max(0.0, 1 - bc))
    expected = {
        "euclidean": np.linalg.norm(a - b),
        "chi2": chi2,
        "kl": kl,
        "js": js,
        "correlation": corr,
        "bhattacharyya": bhat,
    }
    for name, value in expected.items():
        got = baseline(name).pairwise(a[None], b[None])[0, 0]
        assert got == pytest.approx(value, rel=1e-7, abs=1e-10), name


def test_baseline_blocks_change_per_block_distances(small):
    X, _ = small
    three = baseline("js").pairwise(X[:3])
    one = baseline("js", blocks=[39]).pairwise(X[:3])
    assert not np.allclose(three, one)


def test_chi2_lmnn_map_keeps_histograms(small):
    X, Y = small
    metric = Chi2LMNN().fit(X, Y)
    L = metric.L_
    assert np.all(L >= 0)
    np.testing.assert_allclose(L.sum(axis=0), 1.0)
    assert np.all(L[:18, 18:] == 0) and np.all(L[36:, :36] == 0)
    Z = metric.transform(X)
    for s in BLOCKS:
        np.testing.assert_allclose(Z[:, s].sum(axis=1), 1.0)


def test_tree_traversal_matches_scikit_learn(small):
    X, _ = small
    rng = np.random.default_rng(1)
    target = rng.normal(size=(len(X), 4))
    trees = TreeEnsemble.empty(4)
    expected = np.zeros((len(X) + 20, 4))
    query = np.vstack([X, rng.dirichlet(np.ones(39), 20)])
    for depth in (2, 4):
        tree = DecisionTreeRegressor(max_depth=depth, random_state=0).fit(X, target)
        trees = trees.append_sklearn(tree)
        expected += tree.predict(query)
    np.testing.assert_allclose(trees.predict(query), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", METRIC_NAMES)
def test_prepared_reference_gives_the_same_neighbours(name, small):
    X, Y = small
    metric = make_metric(name).fit(X, Y)
    expected = metric.kneighbors(X[:9], X, k=5)
    reference = metric.reference(X)
    got = metric.kneighbors(X[:9], reference, k=5)
    np.testing.assert_array_equal(got[1], expected[1])
    np.testing.assert_allclose(got[0], expected[0], rtol=1e-12, atol=1e-12)
    # grown at its end: the appended rows are prepared alone, the answers do not change
    grown = metric.reference(X[:20]).extended(X[20:])
    np.testing.assert_array_equal(metric.kneighbors(X[:9], grown, k=5)[1], expected[1])
    with pytest.raises(ValueError, match="another metric"):
        make_metric(name).fit(X, Y).kneighbors(X[:2], reference, k=2)
