"""GB-LMNN: LMNN's linear map plus gradient-boosted regression trees (Kedem et al. 2012).

φ(x) = L x + η Σ_t h_t(x), d(x, y) = |φ(x) − φ(y)|.  L comes from a fitted `LMNN`; each
h_t is a multi-output scikit-learn ``DecisionTreeRegressor`` fitted to the negative
gradient of the LMNN loss with respect to φ(x_i) at the training points (normalised to
unit mean row length, so η is a step length in the learned space, where target
neighbours sit at distance ≈ 1).  Candidate impostors (within twice the margin) are
recomputed every ``refresh`` trees; in between, each tree only evaluates those triplets.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
import scipy.sparse as sp
from sklearn.tree import DecisionTreeRegressor

from teachbot.errors import InputError
from teachbot.metrics.base import Metric, as_descriptors, as_similarity, blas_single_thread
from teachbot.metrics.baselines import euclidean_distances
from teachbot.metrics.lmnn import LMNN, check_prior_strength
from teachbot.metrics.trees import TreeEnsemble
from teachbot.metrics.triplets import (
    TripletSet,
    candidate_triplets,
    find_targets,
    squared_euclidean,
)


class GBLMNN(Metric):
    """Non-linear LMNN by gradient boosting.

    Parameters
    ----------
    k, margin, push_weight : as for `LMNN` (used by the linear start and the boosting).
    n_estimators : int
        Number of trees.
    learning_rate : float
        η, the step of each tree (in target-neighbour distances).
    max_depth : int
        Depth of each tree.
    min_samples_leaf : int
        Fewest training points in a leaf (keeps the steps smooth).
    lmnn_max_iter : int
        L-BFGS iterations per round of the linear start.
    refresh : int
        Trees between recomputations of the candidate impostors.
    random_state : int
        Seed of the trees' feature tie-breaking.
    blocks : sequence of int, optional
    linear : LMNN, optional
        An `LMNN` already fitted on the same X and Y (with the same k, margin and
        push_weight) to start from instead of fitting one; only used by ``fit``.
    lmnn_prior_strength : float
        s ≥ 0 of the linear start fitted without ``init``: its pull towards where it
        starts (`LMNN`'s ``prior_strength``).  With ``init``, ``prior_strength`` pulls
        the start towards the prior's map instead.

    Attributes
    ----------
    L_ : (K, K) array
    trees_ : TreeEnsemble
    loss_ : float
        Training loss after the last tree.
    block_sizes_ : tuple of int
    """

    name = "gb-lmnn"

    def __init__(
        self,
        k: int = 3,
        margin: float = 1.0,
        push_weight: float = 1.0,
        n_estimators: int = 50,
        learning_rate: float = 0.05,
        max_depth: int = 5,
        min_samples_leaf: int = 15,
        lmnn_max_iter: int = 100,
        refresh: int = 5,
        random_state: int = 0,
        blocks: Any = None,
        linear: LMNN | None = None,
        init: GBLMNN | None = None,
        prior_strength: float = 0.0,
        lmnn_prior_strength: float = 0.0,
    ) -> None:
        self.k = k
        self.margin = margin
        self.push_weight = push_weight
        self.n_estimators = n_estimators
        self.learning_rate = learning_rate
        self.max_depth = max_depth
        self.min_samples_leaf = min_samples_leaf
        self.lmnn_max_iter = lmnn_max_iter
        self.refresh = refresh
        self.random_state = random_state
        self.blocks = blocks
        self.linear = linear
        self.init = init
        self.prior_strength = prior_strength
        self.lmnn_prior_strength = lmnn_prior_strength

    def _check_params(self) -> None:
        for label in ("n_estimators", "max_depth", "min_samples_leaf", "refresh"):
            value = getattr(self, label)
            if not isinstance(value, int | np.integer) or value < (
                0 if label == "n_estimators" else 1
            ):
                raise InputError(f"{label} must be a positive integer, got {value!r}")
        if not (isinstance(self.learning_rate, int | float) and self.learning_rate > 0):
            raise InputError(f"learning_rate must be positive, got {self.learning_rate!r}")
        check_prior_strength(self.prior_strength)
        check_prior_strength(self.lmnn_prior_strength)

    def fit(self, X: Any, Y: Any) -> Self:
        """Fit LMNN, then boost trees on its loss.  Returns ``self``."""
        self._check_params()
        X = as_descriptors(X)
        Y = as_similarity(Y, len(X))
        init = self.init
        if init is not None and (
            getattr(init, "trees_", None) is None or init.L_.shape[1] != X.shape[1]
        ):
            raise InputError("init must be a GB-LMNN fitted on descriptors of this size")
        linear = self.linear
        if linear is None:
            linear = LMNN(
                k=self.k,
                margin=self.margin,
                push_weight=self.push_weight,
                max_iter=self.lmnn_max_iter,
                blocks=self.blocks,
                init=None if init is None else init.L_,
                prior_strength=(
                    self.prior_strength if init is not None else self.lmnn_prior_strength
                ),
            ).fit(X, Y)
        elif getattr(linear, "L_", None) is None or linear.L_.shape[1] != X.shape[1]:
            raise InputError("linear must be an LMNN fitted on descriptors of this size")
        self.block_sizes_ = linear.block_sizes_
        self.L_ = linear.L_
        trees = TreeEnsemble.empty(self.L_.shape[0]) if init is None else init.trees_
        X32 = X.astype(np.float32)
        n = len(X)
        self.loss_ = np.nan
        with blas_single_thread():
            phi = X @ self.L_.T + trees.predict(X)
            targets = find_targets(squared_euclidean(phi), Y, self.k)
            for t in range(self.n_estimators if targets.count else 0):
                if t % self.refresh == 0:
                    candidates = _Candidates(phi, targets, self.margin, n)
                loss, step = candidates.loss_and_step(phi, self.margin, self.push_weight)
                self.loss_ = loss
                scale = float(np.mean(np.linalg.norm(step, axis=1)))
                if scale <= 0:
                    break
                tree = DecisionTreeRegressor(
                    max_depth=self.max_depth,
                    min_samples_leaf=self.min_samples_leaf,
                    random_state=self.random_state + t,
                ).fit(X32, step / scale)
                trees = trees.append_sklearn(tree, self.learning_rate)
                phi += trees.predict_tree(trees.count - 1, X32)
        self.trees_ = trees
        return self

    def transform(self, X: Any) -> np.ndarray:
        """φ(x) = L x + η Σ_t h_t(x)."""
        self._check_fitted()
        X = as_descriptors(X, "X", self.n_features_)
        return X @ self.L_.T + self.trees_.predict(X)

    def _pairwise(self, A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
        return euclidean_distances(self.transform(A), self.transform(B))

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        params = super().get_params(deep=False)
        params["linear"] = None  # fit-time starting points, not part of the metric
        params["init"] = None
        return params

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"L": self.L_, **self.trees_.to_arrays()}

    def _restore(self, arrays: dict[str, np.ndarray]) -> None:
        L = arrays.get("L")
        K = self.n_features_
        if L is None or L.ndim != 2 or L.shape[1] != K or not 1 <= L.shape[0] <= K:
            raise InputError(f"L must have shape (≤{K}, {K})")
        self.L_ = L
        self.trees_ = TreeEnsemble.from_arrays(arrays, features=K, outputs=L.shape[0])


class _Candidates:
    """Candidate triplets of one refresh, with the scatter matrix of their pairs."""

    def __init__(self, phi: np.ndarray, targets, margin: float, n: int) -> None:
        d = squared_euclidean(phi)
        p, imp = candidate_triplets(d, targets, margin, slack=margin)
        self.triplets = TripletSet(targets, p, imp, n)
        pairs = np.unique(np.concatenate([self.triplets.target_flat, self.triplets.impostor_flat]))
        self.pairs = pairs
        self.a, self.b = pairs // n, pairs % n
        self.target_pos = np.searchsorted(pairs, self.triplets.target_flat)
        self.impostor_pos = np.searchsorted(pairs, self.triplets.impostor_flat)
        columns = np.arange(len(pairs))
        self.scatter = sp.csr_matrix(
            (
                np.concatenate([np.ones(len(pairs)), -np.ones(len(pairs))]),
                (np.concatenate([self.a, self.b]), np.concatenate([columns, columns])),
            ),
            shape=(n, len(pairs)),
        )

    def loss_and_step(
        self, phi: np.ndarray, margin: float, push_weight: float
    ) -> tuple[float, np.ndarray]:
        """The loss and its negative gradient with respect to φ(x_i) (N×K)."""
        diff = phi[self.a] - phi[self.b]
        d = np.einsum("ij,ij->i", diff, diff)
        loss, flat, weight, _ = self.triplets.weights(
            d[self.target_pos], d[self.impostor_pos], margin, push_weight
        )
        w = np.bincount(np.searchsorted(self.pairs, flat), weights=weight, minlength=len(d))
        return loss, -2.0 * (self.scatter @ (w[:, None] * diff))
