"""Regression trees as plain arrays, evaluated without scikit-learn or pickle.

GB-LMNN saves its trees as the arrays of scikit-learn's ``tree_`` (children, feature,
threshold, value) and evaluates them with the vectorised traversal below, after fitting as
well as after loading, so a fresh and a loaded metric give bit-identical distances.  The
traversal follows scikit-learn's: features are compared as float32 (``x <= threshold``
goes left).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from teachbot.errors import InputError

LEAF = -1
# A GB-LMNN file has tens to hundreds of trees; a million one-node trees took 26 s to load
# and 11 s per distance matrix.
MAX_TREES = 5000


@dataclass(frozen=True)
class TreeEnsemble:
    """Trees laid end to end: tree t owns nodes ``offsets[t]:offsets[t + 1]``.

    Child indices are local to their tree (``LEAF`` = −1 for leaves); ``value`` is
    (nodes, outputs).
    """

    offsets: np.ndarray
    left: np.ndarray
    right: np.ndarray
    feature: np.ndarray
    threshold: np.ndarray
    value: np.ndarray

    @classmethod
    def empty(cls, outputs: int) -> TreeEnsemble:
        z = np.zeros(0, dtype=np.int64)
        return cls(np.zeros(1, dtype=np.int64), z, z, z, np.zeros(0), np.zeros((0, outputs)))

    @property
    def count(self) -> int:
        return len(self.offsets) - 1

    def append_sklearn(self, tree, scale: float = 1.0) -> TreeEnsemble:
        """A new ensemble with a fitted ``DecisionTreeRegressor`` added (values × ``scale``)."""
        t = tree.tree_
        value = np.asarray(t.value, dtype=np.float64).reshape(t.node_count, -1) * scale
        return TreeEnsemble(
            offsets=np.append(self.offsets, self.offsets[-1] + t.node_count),
            left=np.concatenate([self.left, np.asarray(t.children_left, dtype=np.int64)]),
            right=np.concatenate([self.right, np.asarray(t.children_right, dtype=np.int64)]),
            feature=np.concatenate([self.feature, np.asarray(t.feature, dtype=np.int64)]),
            threshold=np.concatenate([self.threshold, np.asarray(t.threshold, dtype=np.float64)]),
            value=np.concatenate([self.value, value]),
        )

    def predict_tree(self, index: int, X32: np.ndarray) -> np.ndarray:
        """Output of tree ``index`` for float32 rows ``X32``: (n, outputs)."""
        start, stop = int(self.offsets[index]), int(self.offsets[index + 1])
        left, right = self.left[start:stop], self.right[start:stop]
        feature, threshold = self.feature[start:stop], self.threshold[start:stop]
        node = np.zeros(len(X32), dtype=np.int64)
        rows = np.arange(len(X32))
        for _ in range(stop - start):  # children come after parents: depth < node count
            inner = left[node] != LEAF
            if not inner.any():
                break
            n = node[inner]
            go_left = X32[rows[inner], feature[n]] <= threshold[n]
            node[inner] = np.where(go_left, left[n], right[n])
        return self.value[start:stop][node]

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Σ_t tree_t(X): (n, outputs)."""
        X32 = np.asarray(X, dtype=np.float32)
        out = np.zeros((len(X32), self.value.shape[1]))
        for t in range(self.count):
            out += self.predict_tree(t, X32)
        return out

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "tree_offsets": self.offsets,
            "tree_left": self.left,
            "tree_right": self.right,
            "tree_feature": self.feature,
            "tree_threshold": self.threshold,
            "tree_value": self.value,
        }

    @classmethod
    def from_arrays(
        cls, arrays: dict[str, np.ndarray], features: int, outputs: int
    ) -> TreeEnsemble:
        """Validate saved tree arrays; anything inconsistent raises `InputError`."""
        try:
            offsets = arrays["tree_offsets"]
            parts = [arrays[k] for k in ("tree_left", "tree_right", "tree_feature")]
            threshold, value = arrays["tree_threshold"], arrays["tree_value"]
        except KeyError as exc:
            raise InputError(f"tree array {exc} is missing") from None
        for name, a in zip(("offsets", "left", "right", "feature"), [offsets, *parts], strict=True):
            if a.ndim != 1 or a.dtype.kind not in "iu":
                raise InputError(f"tree {name} must be a 1-D integer array")
        nodes = len(parts[0])
        if any(len(a) != nodes for a in parts) or threshold.shape != (nodes,):
            raise InputError("tree arrays have different lengths")
        if value.shape != (nodes, outputs) or value.dtype.kind != "f":
            raise InputError(f"tree values must be a ({nodes}, {outputs}) float array")
        if threshold.dtype.kind != "f" or not np.all(np.isfinite(value)):
            raise InputError("tree thresholds and values must be finite floats")
        if len(offsets) - 1 > MAX_TREES:
            raise InputError(f"{len(offsets) - 1} trees (at most {MAX_TREES})")
        if (
            len(offsets) < 1
            or offsets[0] != 0
            or offsets[-1] != nodes
            or np.any(np.diff(offsets) < 1)
        ):
            raise InputError("tree offsets do not partition the nodes")
        left, right, feature = (a.astype(np.int64) for a in parts)
        for start, stop in itertools.pairwise(offsets):
            local = np.arange(stop - start)
            lt, rt, ft = left[start:stop], right[start:stop], feature[start:stop]
            leaf = lt == LEAF
            if np.any(leaf != (rt == LEAF)):
                raise InputError("a tree node has exactly one child")
            inner = ~leaf
            # Children after their parent and inside the tree: traversal always ends.
            if np.any(lt[inner] <= local[inner]) or np.any(rt[inner] <= local[inner]):
                raise InputError("tree children must come after their parent")
            if np.any(lt[inner] >= stop - start) or np.any(rt[inner] >= stop - start):
                raise InputError("tree child index out of range")
            if np.any((ft[inner] < 0) | (ft[inner] >= features)):
                raise InputError("tree feature index out of range")
            if not np.all(np.isfinite(threshold[start:stop][inner])):
                raise InputError("tree thresholds must be finite")
        return cls(
            offsets.astype(np.int64),
            left,
            right,
            feature,
            threshold.astype(np.float64),
            value.astype(np.float64),
        )
