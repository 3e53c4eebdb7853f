"""LMNN: a linear map L learned from similarity labels (Weinberger & Saul 2009; paper §5).

d(x, y) = |L x − L y|.  The objective (`teachbot.metrics.triplets`) is minimised over L
with L-BFGS on a fixed set of candidate impostor triplets; the set is rebuilt from the
current map every outer round (candidates within ``margin + slack`` of the targets), until
no triplet outside it violates the margin.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
from scipy.optimize import minimize

from teachbot.errors import InputError
from teachbot.metrics.base import (
    Metric,
    as_descriptors,
    as_similarity,
    blas_single_thread,
    infer_block_sizes,
)
from teachbot.metrics.baselines import euclidean_distances
from teachbot.metrics.triplets import (
    Targets,
    TripletSet,
    candidate_triplets,
    find_targets,
    squared_euclidean,
    typical_target_distance,
)


def check_lmnn_params(k: Any, margin: Any, push_weight: Any, max_iter: Any, max_outer: Any) -> None:
    """Raise `InputError` for parameter values LMNN cannot use."""
    if not isinstance(k, int | np.integer) or k < 1:
        raise InputError(f"k (target neighbours) must be a positive integer, got {k!r}")
    if margin is not None and not (isinstance(margin, int | float) and margin > 0):
        raise InputError(f"margin must be positive, got {margin!r}")
    if not (isinstance(push_weight, int | float) and push_weight >= 0):
        raise InputError(f"push_weight must be non-negative, got {push_weight!r}")
    for label, value in (("max_iter", max_iter), ("max_outer", max_outer)):
        if not isinstance(value, int | np.integer) or value < 1:
            raise InputError(f"{label} must be a positive integer, got {value!r}")


class LMNN(Metric):
    """Large-margin nearest-neighbour metric learned from a similarity matrix.

    Parameters
    ----------
    k : int
        Target neighbours per example (nearest similar examples in the input space).
    margin : float
        Margin in squared distance.  The map starts as I / (median target distance), so
        a target neighbour is at distance ≈ 1 and a margin of 1 is meaningful.
    push_weight : float
        λ, the weight of the impostor hinges against the pull of the targets.
    max_iter : int
        L-BFGS iterations per outer round.
    max_outer : int
        Rounds of rebuilding the candidate impostor set.
    slack : float
        Candidates are impostors within ``margin + slack`` (squared distance).
    blocks : sequence of int, optional
        Descriptor blocks (recorded; the map itself is full).

    Attributes
    ----------
    L_ : (K, K) array
    n_iter_ : int
        L-BFGS iterations in all.
    loss_ : float
    block_sizes_ : tuple of int
    """

    name = "lmnn"

    def __init__(
        self,
        k: int = 3,
        margin: float = 1.0,
        push_weight: float = 1.0,
        max_iter: int = 100,
        max_outer: int = 8,
        slack: float = 1.0,
        blocks: Any = None,
    ) -> None:
        self.k = k
        self.margin = margin
        self.push_weight = push_weight
        self.max_iter = max_iter
        self.max_outer = max_outer
        self.slack = slack
        self.blocks = blocks

    def fit(self, X: Any, Y: Any) -> Self:
        """Learn L from descriptors ``X`` (N×K) and similarities ``Y`` (N×N, 1 / 0 / NaN).

        Returns
        -------
        self
        """
        check_lmnn_params(self.k, self.margin, self.push_weight, self.max_iter, self.max_outer)
        X = as_descriptors(X)
        Y = as_similarity(Y, len(X))
        self.block_sizes_ = infer_block_sizes(X.shape[1], self.blocks)
        base = squared_euclidean(X)
        targets = find_targets(base, Y, self.k)
        L0 = np.eye(X.shape[1]) / np.sqrt(typical_target_distance(base, targets))
        with blas_single_thread():
            self.L_, self.n_iter_, self.loss_ = fit_linear_lmnn(
                X,
                targets,
                L0,
                self.margin,
                self.push_weight,
                self.max_iter,
                self.max_outer,
                self.slack,
            )
        return self

    def transform(self, X: Any) -> np.ndarray:
        """Map descriptors into the learned space: L x."""
        self._check_fitted()
        return as_descriptors(X, "X", self.n_features_) @ self.L_.T

    def _pairwise(self, A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
        return euclidean_distances(A @ self.L_.T, B @ self.L_.T)

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"L": self.L_}

    def _restore(self, arrays: dict[str, np.ndarray]) -> None:
        L = arrays["L"]
        K = self.n_features_
        if L.ndim != 2 or L.shape[1] != K or not 1 <= L.shape[0] <= K:
            raise InputError(f"L must have shape (≤{K}, {K}), got {L.shape}")
        self.L_ = L


def fit_linear_lmnn(
    X: np.ndarray,
    targets: Targets,
    L0: np.ndarray,
    margin: float,
    push_weight: float,
    max_iter: int,
    max_outer: int,
    slack: float,
) -> tuple[np.ndarray, int, float]:
    """Minimise the LMNN loss over a linear map, starting from ``L0``.

    Returns
    -------
    L, iterations, loss
    """
    n = len(X)
    L = L0.copy()
    shape = L.shape
    iterations = 0
    loss = np.nan
    if targets.count == 0:
        return L, 0, 0.0

    def objective(flat: np.ndarray, triplets: TripletSet) -> tuple[float, np.ndarray]:
        M = flat.reshape(shape)
        Z = X @ M.T
        d = squared_euclidean(Z).ravel()
        loss, pairs, weight, _ = triplets.loss_and_weights(d, margin, push_weight)
        grad_z = triplets.euclidean_gradient(Z, pairs, weight)
        return loss, (grad_z.T @ X).ravel()

    for _ in range(max_outer):
        d = squared_euclidean(X @ L.T)
        p, imp = candidate_triplets(d, targets, margin, slack)
        triplets = TripletSet(targets, p, imp, n)
        result = minimize(
            objective,
            L.ravel(),
            args=(triplets,),
            jac=True,
            method="L-BFGS-B",
            options={"maxiter": max_iter},
        )
        L = result.x.reshape(shape)
        iterations += int(result.nit)
        loss = float(result.fun)
        # Done when no triplet outside the candidate set violates the margin now.
        d = squared_euclidean(X @ L.T)
        p_now, l_now = candidate_triplets(d, targets, margin, 0.0)
        if np.all(np.isin(p_now * n + l_now, p * n + imp)):
            break
    return L, iterations, loss
