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
from sklearn.tree import DecisionTreeRegressor

from teachbot.errors import InputError
from teachbot.metrics.base import Metric, as_descriptors, blas_single_thread, prepare_features
from teachbot.metrics.baselines import euclidean_distances
from teachbot.metrics.labels import as_labels
from teachbot.metrics.lmnn import LMNN, check_prior_strength, check_same_features
from teachbot.metrics.trees import TreeEnsemble
from teachbot.metrics.triplets import (
    IMPOSTORS,
    TripletSet,
    find_targets,
    impostor_triplets,
    object_codes,
    target_distances,
    triplet_weights,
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
    impostors : int
        Candidate impostors per example (its nearest differently-labelled examples), for
        the linear start and the boosting.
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
    features : {"raw", "sqrt"}
        What the map and the trees see: the descriptor or its square root (`LMNN`);
        φ(x) = L f(x) + η Σ_t h_t(f(x)).  ``linear`` and ``init`` must map the same.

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
        impostors: int = IMPOSTORS,
        random_state: int = 0,
        blocks: Any = None,
        linear: LMNN | None = None,
        init: GBLMNN | None = None,
        prior_strength: float = 0.0,
        lmnn_prior_strength: float = 0.0,
        features: str = "raw",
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
        self.impostors = impostors
        self.random_state = random_state
        self.blocks = blocks
        self.linear = linear
        self.init = init
        self.prior_strength = prior_strength
        self.lmnn_prior_strength = lmnn_prior_strength
        self.features = features

    def _check_params(self) -> None:
        for label in ("n_estimators", "max_depth", "min_samples_leaf", "refresh", "impostors"):
            value = getattr(self, label)
            if not isinstance(value, int | np.integer) or value < (
                0 if label == "n_estimators" else 1
            ):
                raise InputError(f"{label} must be a positive integer, got {value!r}")
        if not (isinstance(self.learning_rate, int | float) and self.learning_rate > 0):
            raise InputError(f"learning_rate must be positive, got {self.learning_rate!r}")
        check_prior_strength(self.prior_strength)
        check_prior_strength(self.lmnn_prior_strength)
        check_same_features(self.init, self.features)
        check_same_features(self.linear, self.features)

    def fit(self, X: Any, Y: Any, objects: Any = None) -> Self:
        """Fit LMNN, then boost trees on its loss.  Returns ``self``.

        ``Y``: `teachbot.metrics.labels.Labels`, or a dense N×N matrix of 1 / 0 / NaN.
        ``objects``: the objects of each example; targets among other objects, for the
        linear start and the trees alike (`LMNN.fit`).
        """
        self._check_params()
        raw = as_descriptors(X)
        X = prepare_features(raw, self.features)
        Y = as_labels(Y, len(X))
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
                impostors=self.impostors,
                blocks=self.blocks,
                init=None if init is None else init.L_,
                prior_strength=(
                    self.prior_strength if init is not None else self.lmnn_prior_strength
                ),
                features=self.features,
            ).fit(raw, Y, objects)
        elif getattr(linear, "L_", None) is None or linear.L_.shape[1] != X.shape[1]:
            raise InputError("linear must be an LMNN fitted on descriptors of this size")
        self.block_sizes_ = linear.block_sizes_
        self.L_ = linear.L_
        trees = TreeEnsemble.empty(self.L_.shape[0]) if init is None else init.trees_
        X32 = X.astype(np.float32)
        self.loss_ = np.nan
        with blas_single_thread():
            phi = X @ self.L_.T + trees.predict(X)
            codes = None if objects is None else object_codes(objects, len(X))
            targets = find_targets(phi, Y, self.k, codes)
            for t in range(self.n_estimators if targets.count else 0):
                if t % self.refresh == 0:
                    # candidates within twice the margin
                    reach = target_distances(phi, targets) + 2.0 * self.margin
                    p, imp = impostor_triplets(phi, Y, targets, reach, self.impostors)
                    weights = triplet_weights(Y, targets, p, imp)
                    candidates = TripletSet(targets, p, imp, len(X), weights)
                loss, grad = candidates.euclidean(phi, self.margin, self.push_weight)
                step = -grad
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
        """φ(x) = L f(x) + η Σ_t h_t(f(x)), f the ``features``."""
        self._check_fitted()
        X = prepare_features(as_descriptors(X, "X", self.n_features_), self.features)
        return X @ self.L_.T + self.trees_.predict(X)

    def _pairwise(self, A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
        return euclidean_distances(self.transform(A), self.transform(B))

    def _prepare(self, B: np.ndarray) -> np.ndarray:
        return self.transform(B)

    def _prepared_pairwise(self, A: np.ndarray, prepared: np.ndarray) -> np.ndarray:
        return euclidean_distances(self.transform(A), prepared)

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
