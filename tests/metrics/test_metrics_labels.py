"""Sparse labels (groups + pairs): the same information as a dense Y, without N×N."""

from __future__ import annotations

import numpy as np
import pytest
from metric_synthetic import knn_success, make_histograms, similarity_from_labels

from teachbot.errors import InputError
from teachbot.metrics import GBLMNN, LMNN, Chi2LMNN, baseline
from teachbot.metrics.labels import Labels, as_labels
from teachbot.metrics.neighbours import nearest_pairs


def test_groups_and_pairs_say_what_a_dense_y_says():
    labels = Labels.create(5, [0, 0, 1, -1, 1], [(3, 0, 1), (1, 0, 0), (4, 3, 0)])
    Y = labels.to_dense()
    expected = np.array(
        [
            [1, 0, 0, 1, 0],  # (0, 1) explicitly dissimilar despite the group
            [0, 1, 0, np.nan, 0],
            [0, 0, 1, np.nan, 1],
            [1, np.nan, np.nan, 1, 0],
            [0, 0, 1, 0, 1],
        ]
    )
    np.testing.assert_array_equal(Y, expected)
    a, b = np.triu_indices(5, k=1)
    np.testing.assert_array_equal(labels.lookup(a, b), expected[a, b])
    np.testing.assert_array_equal(labels.lookup(b, a), expected[a, b])


def test_a_partition_becomes_groups_and_anything_else_pairs():
    Y = similarity_from_labels(np.array([2, 0, 2, 1, 0]))
    labels = Labels.from_dense(Y)
    assert labels.pair_count == 0
    np.testing.assert_array_equal(labels.to_dense(), Y)
    Y[0, 1] = Y[1, 0] = np.nan
    labels = Labels.from_dense(Y)
    assert labels.pair_count == 9 and np.all(labels.groups == -1)
    np.testing.assert_array_equal(labels.to_dense(), Y)


def test_unlabelled_examples_stay_out_of_the_groups():
    Y = similarity_from_labels(np.array([0, 1, 0, 1]))
    Y[2, :] = Y[:, 2] = np.nan
    Y[2, 2] = 1
    labels = Labels.from_dense(Y)
    assert labels.groups[2] == -1 and labels.pair_count == 0
    np.testing.assert_array_equal(labels.to_dense(), Y)


def test_subset_renumbers_groups_and_pairs():
    labels = Labels.create(6, [0, 1, 0, 1, -1, -1], [(4, 0, 1), (5, 4, 0), (5, 1, 1)])
    sub = labels.subset([4, 0, 5])
    full = labels.to_dense()
    np.testing.assert_array_equal(sub.to_dense(), full[np.ix_([4, 0, 5], [4, 0, 5])])


def test_the_last_statement_of_a_pair_wins_and_bad_labels_are_refused():
    labels = Labels.create(3, None, [(0, 1, 1), (1, 0, 0)])
    assert labels.lookup(np.array([0]), np.array([1]))[0] == 0
    with pytest.raises(InputError):
        Labels.create(3, None, [(0, 3, 1)])
    with pytest.raises(InputError):
        Labels.create(3, None, [(0, 1, 2)])
    with pytest.raises(InputError):
        as_labels(Labels.create(3), 4)


def test_blocked_search_is_exact():
    rng = np.random.default_rng(0)
    Q, R = rng.normal(size=(37, 5)), rng.normal(size=(211, 5))
    import teachbot.metrics.neighbours as neighbours

    original = neighbours.BLOCK_ELEMENTS
    neighbours.BLOCK_ELEMENTS = 500  # many blocks
    try:
        q, r, d2 = nearest_pairs(Q, R, 4)
    finally:
        neighbours.BLOCK_ELEMENTS = original
    D = ((Q[:, None] - R[None]) ** 2).sum(-1)
    expected = np.argsort(D, axis=1)[:, :4]
    np.testing.assert_array_equal(r.reshape(37, 4), expected)
    np.testing.assert_allclose(d2.reshape(37, 4), np.take_along_axis(D, expected, axis=1))
    radius = np.full(37, np.median(D))
    q, r, d2 = nearest_pairs(Q, R, 300, radius=radius)
    assert len(q) == int((D < radius[:, None]).sum())


@pytest.mark.parametrize(
    "make", [LMNN, Chi2LMNN, lambda: GBLMNN(n_estimators=5)], ids=["lmnn", "chi2", "gb"]
)
def test_sparse_and_dense_labels_fit_the_same_metric(make):
    X, classes = make_histograms(n=90, classes=3, seed=4)
    Y = similarity_from_labels(classes)
    dense = make().fit(X, Y)
    sparse = make().fit(X, Labels.create(len(X), classes))
    np.testing.assert_allclose(dense.pairwise(X[:10]), sparse.pairwise(X[:10]))


def test_fit_on_5000_scenes_with_30_percent_of_labels_missing_beats_euclidean():
    """Issue 14, must show 4: a lifetime-sized fit with incomplete labels still generalises."""
    X, classes = make_histograms(n=6000, classes=6, seed=8)
    train, test = np.arange(5000), np.arange(5000, 6000)
    rng = np.random.default_rng(1)
    groups = classes[train].copy()
    missing = rng.random(len(train)) < 0.30
    groups[missing] = -1  # 30 % of the scenes carry no relation label
    # and some teacher-style pairs among them, half of those 30 % labelled with one partner
    some = np.flatnonzero(missing)[::2]
    partners = rng.integers(0, len(train), len(some))
    pairs = np.column_stack([some, partners, (classes[some] == classes[partners]).astype(int)])
    labels = Labels.create(len(train), groups, pairs)
    similar = (classes[test][:, None] == classes[train][None, :]).astype(float)
    metric = LMNN().fit(X[train], labels)
    learned = knn_success(metric.pairwise(X[test], X[train]), similar)
    euclidean = knn_success(baseline("euclidean").pairwise(X[test], X[train]), similar)
    assert learned > euclidean + 0.03, (learned, euclidean)
