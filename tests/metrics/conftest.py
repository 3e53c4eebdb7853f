"""Fixtures of the metric tests: small synthetic descriptor sets (no geometry needed)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest
from metric_synthetic import make_histograms, similarity_from_labels


@pytest.fixture(scope="session")
def histograms() -> tuple[np.ndarray, np.ndarray]:
    """(X, labels): 240 descriptors of 39 values in 4 overlapping classes."""
    return make_histograms(n=240, classes=4, seed=3)


@pytest.fixture(scope="session")
def small() -> tuple[np.ndarray, np.ndarray]:
    """(X, Y) of 60 descriptors: enough to fit every metric in well under a second."""
    X, labels = make_histograms(n=60, classes=3, seed=5)
    return X, similarity_from_labels(labels)


@dataclass
class _Scene:
    name: str
    relation: str


@dataclass
class FakeDataset:
    """The parts of `teachbot.datasets.Dataset` the evaluation uses, on synthetic descriptors."""

    X: np.ndarray
    relations: list[str]
    splits: list[tuple[list[str], list[str]]] = field(default_factory=list)

    @property
    def scenes(self) -> list[_Scene]:
        return [_Scene(f"s{i}", r) for i, r in enumerate(self.relations)]

    def base(self) -> FakeDataset:
        return self

    def descriptors(self, preset: str = "iros2017", leaf: float = 0.03) -> np.ndarray:
        return self.X

    def similarity(self) -> np.ndarray:
        r = np.asarray(self.relations)
        return (r[:, None] == r[None, :]).astype(float)


@pytest.fixture
def fake_dataset() -> FakeDataset:
    names = ["on_top", "inside", "next_to", "inclined"]
    X, labels = make_histograms(n=120, classes=4, seed=11)
    relations = [names[c] for c in labels]
    rng = np.random.default_rng(0)
    splits = []
    for _ in range(3):
        order = rng.permutation(len(X))
        splits.append(([f"s{i}" for i in order[:90]], [f"s{i}" for i in order[90:]]))
    return FakeDataset(X, relations, splits)
