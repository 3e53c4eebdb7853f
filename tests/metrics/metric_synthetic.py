"""Synthetic descriptors for the metric tests: Dirichlet histograms of a few classes.

Three blocks (18, 18, 3) like the default descriptor; classes share most of their
Dirichlet parameters, so the classes overlap and a plain Euclidean 5-NN is imperfect,
and a few "noise" bins vary a lot without telling the classes apart, which is what a
learned metric can discount.
"""

from __future__ import annotations

import numpy as np

BLOCKS = (18, 18, 3)


def make_histograms(
    n: int = 240, classes: int = 4, seed: int = 0, separation: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """(X (n, 39), labels (n,)) with every block summing to 1."""
    rng = np.random.default_rng(seed)
    labels = np.arange(n) % classes
    rng.shuffle(labels)
    blocks = []
    for size in BLOCKS:
        shared = rng.uniform(0.5, 2.0, size)
        shared[: max(1, size // 3)] *= 6.0  # loud bins that do not depend on the class
        specific = np.stack(
            [shared + separation * rng.dirichlet(np.ones(size)) * size / 3 for _ in range(classes)]
        )
        alpha = specific[labels] * 3.0
        blocks.append(np.stack([rng.dirichlet(a) for a in alpha]))
    return np.concatenate(blocks, axis=1), labels


def similarity_from_labels(labels: np.ndarray) -> np.ndarray:
    """Y[i, j] = 1 when the labels agree, else 0."""
    return (labels[:, None] == labels[None, :]).astype(float)


def knn_success(distances: np.ndarray, similar: np.ndarray, k: int = 5) -> float:
    """Fraction of queries with at least ⌈k/2⌉ similar among their k nearest."""
    nearest = np.argsort(distances, axis=1, kind="stable")[:, :k]
    hits = np.take_along_axis(similar, nearest, axis=1).sum(axis=1)
    return float(np.mean(hits >= (k // 2 + 1)))
