"""The new-objects protocol of ``teachbot eval knn``: object-disjoint partitions.

A metric that memorises which relation each object pair shows in training retrieves well
on random splits (the test scenes' pairs were seen) and must fail on object-disjoint
partitions; a metric of the relation itself passes both.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest
from click.testing import CliRunner

import teachbot.evaluation.knn as knn
from teachbot.cli import cli, main
from teachbot.errors import InputError
from teachbot.evaluation.knn import knn_experiment, object_partitions, scene_models

OBJECTS = [f"obj{i}" for i in range(12)]
RELATIONS = 3


def _toy(seed: int = 0, scenes: int = 600):
    """Scenes of random object pairs; each pair always shows the same relation.

    Descriptor: a noisy relation signal (3 values) next to the pair's identity (one-hot of
    reference and object, 24 values); the relation is readable from the signal alone.
    """
    rng = np.random.default_rng(seed)
    pair_relation = rng.integers(RELATIONS, size=(len(OBJECTS), len(OBJECTS)))
    refs = rng.integers(len(OBJECTS), size=scenes)
    objs = (refs + rng.integers(1, len(OBJECTS), size=scenes)) % len(OBJECTS)
    relation = pair_relation[refs, objs]
    signal = np.eye(RELATIONS)[relation] + rng.normal(0.0, 0.35, (scenes, RELATIONS))
    identity = np.concatenate([np.eye(len(OBJECTS))[refs], np.eye(len(OBJECTS))[objs]], axis=1)
    X = np.concatenate([signal, identity], axis=1)
    Y = (relation[:, None] == relation[None, :]).astype(float)
    models = [(OBJECTS[a], OBJECTS[b]) for a, b in zip(refs, objs, strict=True)]
    return X, Y, models


class PairMemoriser:
    """Remembers, per object pair seen in training, which training scenes are similar to it.

    Two scenes are at distance 0 when their pairs were seen and the remembered relations
    agree, else 1: it knows the objects, not the relation.
    """

    name = "memoriser"

    def fit(self, X, Y):
        identity = np.asarray(X)[:, RELATIONS:]
        group = -np.ones(len(X), dtype=int)
        for i in range(len(X)):  # connected components of Y == 1: the training relations
            if group[i] < 0:
                group[np.asarray(Y[i]) == 1] = i
        self.pairs_ = {tuple(row.nonzero()[0]): g for row, g in zip(identity, group, strict=True)}
        return self

    def _groups(self, X):
        identity = np.asarray(X)[:, RELATIONS:]
        return np.array(
            [self.pairs_.get(tuple(row.nonzero()[0]), -1 - i) for i, row in enumerate(identity)]
        )

    def pairwise(self, A, B):
        a, b = self._groups(A), self._groups(B)
        return (a[:, None] != b[None, :]).astype(float)


def _random_splits(n: int, count: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    splits = []
    for _ in range(count):
        order = rng.permutation(n)
        cut = int(0.75 * n)
        splits.append((order[:cut], order[cut:]))
    return splits


@pytest.fixture
def with_memoriser(monkeypatch):
    original = knn.make_metric

    def make(kind, **params):
        return PairMemoriser() if kind == "memoriser" else original(kind, **params)

    monkeypatch.setattr(knn, "make_metric", make)
    monkeypatch.setattr(knn, "METRIC_NAMES", (*knn.METRIC_NAMES, "memoriser"))
    monkeypatch.setitem(knn.DISPLAY_NAMES, "memoriser", "Memoriser")


def test_partitions_are_object_disjoint_and_seeded():
    _, _, models = _toy()
    partitions = object_partitions(models, count=6, seed=3)
    assert len(partitions) == 6
    for train, test in partitions:
        train_objects = {name for i in train for name in models[i]}
        test_objects = {name for i in test for name in models[i]}
        assert train_objects and test_objects and not train_objects & test_objects
        assert len(train) > 5 and len(test) > 5
    again = object_partitions(models, count=6, seed=3)
    assert all(
        np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        for a, b in zip(partitions, again, strict=True)
    )
    other = object_partitions(models, count=6, seed=4)
    assert any(not np.array_equal(a[0], b[0]) for a, b in zip(partitions, other, strict=True))


def test_a_metric_that_memorises_objects_fails_the_new_objects_protocol(with_memoriser):
    X, Y, models = _toy()
    # The memoriser sees the identity columns; Euclidean only the relation signal.
    random = knn_experiment(X, Y, _random_splits(len(X), 5), methods=["memoriser"])
    euclid_random = knn_experiment(X[:, :RELATIONS], Y, _random_splits(len(X), 5), ["euclidean"])
    partitions = object_partitions(models, count=5, seed=0)
    new = knn_experiment(X, Y, partitions, methods=["memoriser"], retrieve_from="test")
    euclid_new = knn_experiment(
        X[:, :RELATIONS], Y, partitions, methods=["euclidean"], retrieve_from="test"
    )
    assert random.methods[0].mean > 0.95  # it knows every test pair from training
    assert new.methods[0].mean < 0.6  # about chance for three relations
    assert euclid_random.methods[0].mean > 0.8 and euclid_new.methods[0].mean > 0.8
    assert new.protocol == "new-objects" and random.protocol == "random"


def test_new_objects_retrieves_among_test_scenes_without_itself():
    X, Y, models = _toy(scenes=200)
    partitions = object_partitions(models, count=2, seed=1)
    # With k = 1 and two copies of each test scene, the copy is the nearest other scene.
    train, test = partitions[0]
    doubled_X = np.concatenate([X, X[test]])
    copies = np.arange(len(X), len(X) + len(test))
    n = len(doubled_X)
    doubled_Y = np.zeros((n, n))
    doubled_Y[: len(X), : len(X)] = Y
    doubled_Y[len(X) :, : len(X)] = Y[test]
    doubled_Y[: len(X), len(X) :] = Y[:, test]
    doubled_Y[len(X) :, len(X) :] = Y[np.ix_(test, test)]
    split = [(train, np.concatenate([test, copies]))]
    result = knn_experiment(doubled_X, doubled_Y, split, ["euclidean"], k=1, retrieve_from="test")
    assert result.methods[0].mean == 1.0


def test_too_few_objects_or_scenes_is_an_input_error():
    with pytest.raises(InputError):
        object_partitions([("a", "b"), ("b", "c")] * 10, count=1)
    with pytest.raises(InputError):
        object_partitions([("a", "b"), ("c", "d"), ("a", "c")], count=1)


@dataclass
class _Placement:
    model: str


@dataclass
class _Scene:
    name: str
    relation: str
    reference: _Placement
    object: _Placement


@dataclass
class _Dataset:
    X: np.ndarray
    relations_: list[int]
    models: list[tuple[str, str]]
    splits: list = field(default_factory=list)

    @property
    def scenes(self):
        return [
            _Scene(f"s{i}", str(r), _Placement(f"builtin:{a}@1.1x1x1"), _Placement(f"builtin:{b}"))
            for i, (r, (a, b)) in enumerate(zip(self.relations_, self.models, strict=True))
        ]

    def base(self):
        return self

    def descriptors(self, preset="iros2017", leaf=0.03):
        return self.X

    def similarity(self):
        r = np.asarray(self.relations_)
        return (r[:, None] == r[None, :]).astype(float)


@pytest.fixture
def toy_dataset(monkeypatch):
    import teachbot.datasets as datasets

    X, Y, models = _toy(scenes=300)
    relations = [min(np.flatnonzero(Y[i] == 1)) for i in range(len(Y))]
    names = [f"s{i}" for i in range(len(X))]
    dataset = _Dataset(
        np.abs(X[:, :RELATIONS]) + 0.01, relations, models, [(names[:225], names[225:])]
    )
    monkeypatch.setattr(datasets, "default_dataset", lambda seed=0: dataset)
    return dataset


def test_scene_models_are_families(toy_dataset):
    models = scene_models(toy_dataset)
    assert models[0] == toy_dataset.models[0]  # "builtin:obj3@1.1x1x1" counts as obj3


def test_eval_knn_new_objects_json(toy_dataset):
    args = ["eval", "knn", "--protocol", "new-objects", "--partitions", "2", "--json"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["protocol"] == "new-objects" and payload["partitions"] == 2
    assert payload["k"] == 5 and len(payload["methods"]) == 9
    random = json.loads(CliRunner().invoke(cli, ["eval", "knn", "--splits", "1", "--json"]).stdout)
    assert "protocol" not in random  # Table I keeps its shape


def test_eval_knn_new_objects_too_few_objects_exits_2(monkeypatch, capsys):
    import teachbot.datasets as datasets

    X, _, _ = _toy(scenes=60)
    dataset = _Dataset(np.abs(X[:, :RELATIONS]), [0, 1, 2] * 20, [("a", "b"), ("b", "c")] * 30)
    monkeypatch.setattr(datasets, "default_dataset", lambda seed=0: dataset)
    with pytest.raises(SystemExit) as exc:
        main(["eval", "knn", "--protocol", "new-objects"])
    assert exc.value.code == 2
    assert "object models" in capsys.readouterr().err
