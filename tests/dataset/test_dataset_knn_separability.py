"""The base relations are separable, but not trivially (issue 3, paper §7.C)."""

from __future__ import annotations

import numpy as np


def euclidean_knn_success(descriptors, relations, names, splits, k=5, needed=3):
    """Per split: fraction of test scenes with at least ``needed`` of their ``k`` nearest
    training scenes (Euclidean distance) showing the same relation."""
    index = {name: i for i, name in enumerate(names)}
    relations = np.asarray(relations)
    rates = []
    for train, test in splits:
        a = np.array([index[n] for n in train])
        b = np.array([index[n] for n in test])
        squared = ((descriptors[b, None, :] - descriptors[None, a, :]) ** 2).sum(axis=-1)
        nearest = np.argsort(squared, axis=1, kind="stable")[:, :k]
        same = (relations[a][nearest] == relations[b][:, None]).sum(axis=1)
        rates.append(float(np.mean(same >= needed)))
    return np.array(rates)


def test_euclidean_5nn_success_is_between_70_and_92_percent(dataset):
    base = dataset.base()
    descriptors = base.descriptors("iros2017", 0.03)
    assert descriptors.shape == (546, 39)
    rates = euclidean_knn_success(descriptors, base.relations, base.names, base.splits)
    assert len(rates) == 15
    mean = 100 * rates.mean()
    print(f"Euclidean 5-NN success: {mean:.2f} % ± {100 * rates.std():.2f} (15 splits)")
    assert 70.0 <= mean <= 92.0


def test_descriptors_are_cached_and_shared_with_views(dataset):
    full = dataset.descriptors()
    assert dataset.descriptors() is full
    base = dataset.base()
    held = dataset.held_out_scenes()
    assert np.array_equal(base.descriptors(), full[: len(base)])
    assert np.array_equal(held.descriptors(), full[len(base) :])
    assert np.allclose(full.sum(axis=1), 3.0)  # three normalised histograms


def test_similarity_matrix(dataset):
    base = dataset.base()
    y = base.similarity()
    assert y.shape == (546, 546)
    assert np.all(np.diag(y) == 1)
    assert y.sum() == 6 * 91 * 91
