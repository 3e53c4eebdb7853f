"""LMNN: a linear map L learned from similarity labels (Weinberger & Saul 2009; paper §5).

d(x, y) = |L x − L y|.  The objective (`teachbot.metrics.triplets`) is minimised over L
with L-BFGS on a fixed set of candidate impostor triplets; the set is rebuilt from the
current map every outer round (candidates within ``margin + slack`` of the targets), until
no triplet outside it violates the margin.
"""

from __future__ import annotations

from dataclasses import dataclass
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


def check_prior_strength(prior_strength: Any) -> None:
    """Raise `InputError` unless ``prior_strength`` is a non-negative number."""
    if not (isinstance(prior_strength, int | float) and prior_strength >= 0):
        raise InputError(f"prior_strength must be non-negative, got {prior_strength!r}")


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
    init : (K', K) array or fitted LMNN, optional
        Start from this map instead of the scaled identity, and choose the target
        neighbours under it (a warm start: refining a prior metric on new data).  A
        fit-time starting point, not part of the saved metric.
    prior_strength : float
        s ≥ 0: adds s · T · ‖L − L0‖² / ‖L0‖² to the loss (T target pairs, L0 the start),
        so a relative change of the map weighs against the pull of T target pairs.  With
        ``init`` the prior metric, the map moves only as far as the new labels insist:
        the local metric of a teaching session, learned from a few dozen scenes, stays a
        refinement of the prior (the idea of ITML's regulariser towards a prior metric).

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
        init: Any = None,
        prior_strength: float = 0.0,
    ) -> None:
        self.k = k
        self.margin = margin
        self.push_weight = push_weight
        self.max_iter = max_iter
        self.max_outer = max_outer
        self.slack = slack
        self.blocks = blocks
        self.init = init
        self.prior_strength = prior_strength

    def fit(self, X: Any, Y: Any) -> Self:
        """Learn L from descriptors ``X`` (N×K) and similarities ``Y`` (N×N, 1 / 0 / NaN).

        Returns
        -------
        self
        """
        check_lmnn_params(self.k, self.margin, self.push_weight, self.max_iter, self.max_outer)
        check_prior_strength(self.prior_strength)
        X = as_descriptors(X)
        Y = as_similarity(Y, len(X))
        self.block_sizes_ = infer_block_sizes(X.shape[1], self.blocks)
        if self.init is None:
            base = squared_euclidean(X)
            targets = find_targets(base, Y, self.k)
            L0 = np.eye(X.shape[1]) / np.sqrt(typical_target_distance(base, targets))
        else:
            L0 = initial_map(self.init, X.shape[1])
            targets = find_targets(squared_euclidean(X @ L0.T), Y, self.k)
        with blas_single_thread():
            schedule = Schedule(
                self.margin,
                self.push_weight,
                self.max_iter,
                self.max_outer,
                self.slack,
                self.prior_strength,
            )
            self.L_, self.n_iter_, self.loss_ = fit_linear_lmnn(X, targets, L0, schedule)
        return self

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        params = super().get_params(deep=False)
        params["init"] = None  # a fit-time starting point, not part of the metric
        return params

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


def initial_map(init: Any, n_features: int) -> np.ndarray:
    """The (K', K) starting map of ``init``: an array or a fitted metric with ``L_``."""
    L0 = getattr(init, "L_", init)
    try:
        L0 = np.array(L0, dtype=float)
    except (TypeError, ValueError) as exc:
        what = type(init).__name__
        raise InputError(f"init must be a map or a fitted metric, got {what}") from exc
    if L0.ndim != 2 or L0.shape[1] != n_features or not 1 <= L0.shape[0] <= n_features:
        raise InputError(f"init must have shape (≤{n_features}, {n_features}), got {L0.shape}")
    if not np.all(np.isfinite(L0)):
        raise InputError("init must be finite")
    return L0


@dataclass(frozen=True)
class Schedule:
    """The LMNN loss's settings and the optimiser's budget (LMNN and χ²-LMNN alike).

    ``prior_strength`` = s > 0 adds s · T · ‖L − L0‖² / ‖L0‖² (T target pairs), a pull of
    the map towards where it started.
    """

    margin: float
    push_weight: float
    max_iter: int
    max_outer: int
    slack: float
    prior_strength: float = 0.0


def fit_linear_lmnn(
    X: np.ndarray, targets: Targets, L0: np.ndarray, schedule: Schedule
) -> tuple[np.ndarray, int, float]:
    """Minimise the LMNN loss over a linear map, starting from ``L0``.

    Returns
    -------
    L, iterations, loss
    """
    margin, push_weight, slack = schedule.margin, schedule.push_weight, schedule.slack
    max_iter, max_outer, prior_strength = (
        schedule.max_iter,
        schedule.max_outer,
        schedule.prior_strength,
    )
    n = len(X)
    L = L0.copy()
    shape = L.shape
    iterations = 0
    loss = np.nan
    if targets.count == 0:
        return L, 0, 0.0
    penalty_scale = prior_strength * targets.count / max(float(np.sum(L0**2)), 1e-300)

    def objective(flat: np.ndarray, triplets: TripletSet) -> tuple[float, np.ndarray]:
        M = flat.reshape(shape)
        Z = X @ M.T
        d = squared_euclidean(Z).ravel()
        loss, pairs, weight, _ = triplets.loss_and_weights(d, margin, push_weight)
        grad = triplets.euclidean_gradient(Z, pairs, weight).T @ X
        if penalty_scale > 0:
            change = M - L0
            loss += penalty_scale * float(np.sum(change**2))
            grad = grad + 2.0 * penalty_scale * change
        return loss, grad.ravel()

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
