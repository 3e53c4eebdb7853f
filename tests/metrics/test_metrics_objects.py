"""Target neighbours among other objects (``fit(X, Y, objects=...)``).

A scene's nearest scenes of its own relation are often scenes of the same objects; pulled
towards them, a metric learns to recognise the objects.  Given each example's objects, the
learned kinds choose the targets among similar examples of other objects instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from metric_synthetic import knn_success

from teachbot.errors import InputError
from teachbot.metrics import GBLMNN, LMNN, Chi2LMNN, baseline
from teachbot.metrics.labels import Labels
from teachbot.metrics.triplets import find_targets, object_codes


def _shared(codes: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    return np.array([bool(set(codes[a]) & set(codes[b])) for a, b in zip(i, j, strict=True)])


def test_object_codes_name_equal_objects_alike():
    codes = object_codes([("cup", "box"), ("box", "bowl"), (None, "cup")], 3)
    assert codes.shape == (3, 2)
    assert codes[0, 0] == codes[2, 1] and codes[0, 1] == codes[1, 0]
    assert codes[2, 0] == -1
    assert object_codes(["a", "b", "a"], 3).shape == (3, 1)
    with pytest.raises(InputError):
        object_codes([("a", "b"), ("c",)], 2)
    with pytest.raises(InputError):
        object_codes(["a"], 2)


def test_targets_are_of_other_objects_when_there_are_any():
    rng = np.random.default_rng(0)
    n = 60
    X = rng.normal(size=(n, 3))
    labels = Labels.create(n, np.repeat([0, 1], n // 2))
    # three object pairs that share a family two by two, and one of its own
    pairs = [("cup", "box"), ("box", "bowl"), ("bowl", "cup"), ("pot", "lid")]
    codes = object_codes([pairs[i % 4] for i in range(n)], n)
    plain = find_targets(X, labels, 3)
    assert _shared(codes, plain.i, plain.j).mean() > 0.3  # the nearest often share
    cross = find_targets(X, labels, 3, codes)
    shared = _shared(codes, cross.i, cross.j)
    # cup/box, box/bowl and bowl/cup scenes only have pot/lid scenes to go to, and those
    # are 7 or 8 per group: enough for 3 targets each, none sharing an object
    assert not shared.any()
    assert np.array_equal(np.bincount(cross.i, minlength=n), np.full(n, 3))
    assert np.all(labels.lookup(cross.i, cross.j) == 1)


def test_too_few_scenes_of_other_objects_fall_back_to_any():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(20, 2))
    labels = Labels.create(20, np.zeros(20, dtype=int))
    objects = ["a"] * 19 + ["b"]
    targets = find_targets(X, labels, 3, object_codes(objects, 20))
    assert np.array_equal(np.bincount(targets.i, minlength=20), np.full(20, 3))
    codes = object_codes(objects, 20)
    for i in range(19):  # the one scene of other objects comes first, then the nearest
        mine = targets.j[targets.i == i]
        assert mine[0] == 19
        others = [j for j in range(20) if j not in (i, 19)]
        d = ((X[others] - X[i]) ** 2).sum(axis=1)
        assert set(mine[1:]) == {others[t] for t in np.argsort(d)[:2]}
    # everything of one object: the plain choice
    same = find_targets(X, labels, 3, object_codes(["a"] * 20, 20))
    plain = find_targets(X, labels, 3)
    assert np.array_equal(same.i, plain.i) and np.array_equal(same.j, plain.j)
    assert not _shared(codes, targets.i[targets.i == 19], targets.j[targets.i == 19]).any()


def _memorising_toy(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two relation dimensions, four object dimensions; training objects show one relation.

    Objects 0–8 each appear in 4 scenes of relation o % 3 (the training set), objects 9–14
    in 3 scenes of each relation (new objects).  In training a scene's nearest scenes of its
    relation are copies of its own object, so a metric pulled towards them learns the
    objects (and shrinks the relation's dimensions, where the copies differ).
    """
    rng = np.random.default_rng(seed)
    offsets = rng.normal(scale=2.0, size=(15, 4))
    centres = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.7]])
    X, relation, obj = [], [], []
    for o in range(15):
        for r in [o % 3] * 4 if o < 9 else [0, 1, 2] * 3:
            relation_part = centres[r] + rng.normal(scale=0.4, size=2)
            X.append(np.r_[relation_part, offsets[o] + rng.normal(scale=0.1, size=4)])
            relation.append(r)
            obj.append(f"object {o}")
    return np.array(X), np.array(relation), np.array(obj)


@pytest.mark.parametrize("make", [LMNN, lambda: GBLMNN(n_estimators=20)], ids=["lmnn", "gb-lmnn"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_targets_of_other_objects_carry_over_to_new_objects(make, seed):
    X, relation, obj = _memorising_toy(seed)
    train = np.array([int(o.split()[1]) < 9 for o in obj])
    test = ~train
    Y = (relation[train, None] == relation[None, train]).astype(float)
    similar = (relation[test, None] == relation[None, test]).astype(float)

    def success(metric) -> float:
        D = metric.pairwise(X[test], X[test])
        np.fill_diagonal(D, np.inf)
        return knn_success(D, similar)

    euclidean = success(baseline("euclidean").fit(X[train]))
    plain = success(make().fit(X[train], Y))
    cross = success(make().fit(X[train], Y, objects=obj[train]))
    assert plain < euclidean + 0.05  # it learnt the objects: no better than no learning
    assert cross > 0.7 and cross > plain + 0.5, (euclidean, plain, cross)


@pytest.mark.parametrize(
    "make", [LMNN, Chi2LMNN, lambda: GBLMNN(n_estimators=10)], ids=["lmnn", "chi2", "gb"]
)
def test_objects_that_no_two_examples_share_change_nothing(small, make):
    X, Y = small
    plain = make().fit(X, Y)
    own = make().fit(X, Y, objects=[(f"r{i}", f"o{i}") for i in range(len(X))])
    np.testing.assert_array_equal(plain.pairwise(X[:10], X), own.pairwise(X[:10], X))
    few = make().fit(X, Y, objects=[(f"r{i % 4}", f"o{i % 5}") for i in range(len(X))])
    assert not np.allclose(plain.pairwise(X[:10], X), few.pairwise(X[:10], X))
