"""χ²-LMNN: a simplex-preserving linear map with the χ² distance (Kedem et al. 2012).

x ↦ L x with L block-diagonal over the descriptor's histogram blocks and every block
column-stochastic (non-negative, columns summing to 1), so each mapped block is still a
histogram; d(x, y) = χ²(L x, L y) = ½ Σ (a − b)² / (a + b).  Each column of a block is the
softmax of an unconstrained column, so L-BFGS runs without constraints.  The loss is
LMNN's (`teachbot.metrics.triplets`) with χ² in place of the squared distance.
Neighbours are searched under the squared Hellinger distance H² = Σ (√a − √b)², which
bounds χ² on both sides (½ H² ≤ χ² ≤ H²), then ranked by χ² itself.
"""

from __future__ import annotations

from typing import Any, Self

import numba
import numpy as np
from scipy.optimize import minimize

from teachbot.errors import InputError
from teachbot.metrics.base import (
    Metric,
    as_descriptors,
    blas_single_thread,
    block_slices,
    infer_block_sizes,
)
from teachbot.metrics.baselines import chi2_distances
from teachbot.metrics.labels import Labels, as_labels
from teachbot.metrics.lmnn import Schedule, check_lmnn_params, check_prior_strength, initial_map
from teachbot.metrics.triplets import (
    IMPOSTORS,
    SearchSpace,
    Targets,
    TripletSet,
    find_targets,
    impostor_triplets,
    object_codes,
    triplet_weights,
)

# A block column is M[:, c] / Σ M[:, c] with M ≥ 0 (L-BFGS-B bounds): the identity is
# reachable exactly and zero entries keep a gradient, unlike a softmax that saturates.
# The column sums are pinned near 1 by a small penalty (the map ignores their scale).
_SCALE_PENALTY = 1e-3


def _normalise_columns(M: np.ndarray) -> np.ndarray:
    return M / np.maximum(M.sum(axis=0, keepdims=True), 1e-12)


@numba.njit(cache=True, fastmath=False)
def _pair_chi2(Z: np.ndarray, pa: np.ndarray, pb: np.ndarray) -> np.ndarray:  # pragma: no cover
    out = np.empty(len(pa))
    for u in range(len(pa)):
        a, b = pa[u], pb[u]
        total = 0.0
        for f in range(Z.shape[1]):
            s = Z[a, f] + Z[b, f]
            if s > 0.0:
                t = Z[a, f] - Z[b, f]
                total += t * t / s
        out[u] = 0.5 * total
    return out


@numba.njit(cache=True, fastmath=False)
def _pair_chi2_gradient(
    Z: np.ndarray, pa: np.ndarray, pb: np.ndarray, w: np.ndarray
) -> np.ndarray:  # pragma: no cover
    """∂/∂Z of Σ_u w_u χ²(z_pa[u], z_pb[u])."""
    grad = np.zeros_like(Z)
    for u in range(len(pa)):
        wu = w[u]
        if wu == 0.0:
            continue
        a, b = pa[u], pb[u]
        for f in range(Z.shape[1]):
            s = Z[a, f] + Z[b, f]
            if s > 0.0:
                r = (Z[a, f] - Z[b, f]) / s
                h = 0.5 * r * r
                grad[a, f] += wu * (r - h)
                grad[b, f] -= wu * (r + h)
    return grad


class Chi2LMNN(Metric):
    """LMNN with the χ² distance on a learned histogram-to-histogram map.

    Parameters
    ----------
    k : int
        Target neighbours per example (nearest similar ones under χ² in the input space).
    margin : float or None
        Margin in χ² units; ``None``: the median χ² distance of the target pairs in the
        input space, or under ``init`` when given (the map cannot rescale χ², so the
        margin has to match its scale).
    push_weight : float
        λ, weight of the impostor hinges.
    max_iter, max_outer : int
        L-BFGS iterations per round, rounds of rebuilding the candidate impostors.
    slack : float
        Candidates are impostors within (1 + slack) · margin of the target.
    impostors : int
        Candidate impostors per example (its nearest differently-labelled examples).
    blocks : sequence of int, optional
        Histogram blocks; default: the descriptor preset's (18, 18, 3 for 39 values).
    init : (K, K) array or fitted Chi2LMNN, optional
        Start from this block-diagonal column-stochastic map instead of the identity, and
        choose the target neighbours under it (a warm start).  A fit-time starting point,
        not part of the saved metric.
    prior_strength : float
        s ≥ 0: adds s · T · ‖B − B0‖² / ‖B0‖² over the blocks B of the map (T target
        pairs, B0 the start); see `LMNN`.

    Attributes
    ----------
    L_ : (K, K) block-diagonal column-stochastic array
    margin_ : float
    n_iter_ : int
    loss_ : float
    block_sizes_ : tuple of int
    """

    name = "chi2-lmnn"

    def __init__(
        self,
        k: int = 3,
        margin: float | None = None,
        push_weight: float = 1.0,
        max_iter: int = 60,
        max_outer: int = 4,
        slack: float = 1.0,
        impostors: int = IMPOSTORS,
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
        self.impostors = impostors
        self.blocks = blocks
        self.init = init
        self.prior_strength = prior_strength

    def fit(self, X: Any, Y: Any, objects: Any = None) -> Self:
        """Learn the block maps from descriptors ``X`` and labels ``Y``.  Returns self.

        ``Y``: `teachbot.metrics.labels.Labels`, or a dense N×N matrix of 1 / 0 / NaN.
        ``objects``: the objects of each example; targets among other objects (`LMNN.fit`).
        """
        check_lmnn_params(
            self.k, self.margin, self.push_weight, self.max_iter, self.max_outer, self.impostors
        )
        check_prior_strength(self.prior_strength)
        X = as_descriptors(X)
        if np.any(X < 0):
            raise InputError("χ²-LMNN needs non-negative histograms")
        labels = as_labels(Y, len(X))
        self.block_sizes_ = infer_block_sizes(X.shape[1], self.blocks)
        initial = self._initial_blocks(X.shape[1])
        with blas_single_thread():
            mapped = X if self.init is None else X @ _assemble(initial, self.block_sizes_).T
            space = chi2_space(np.ascontiguousarray(mapped))
            codes = None if objects is None else object_codes(objects, len(X))
            targets = find_targets(space, labels, self.k, codes)
            if self.margin is None:
                typical = np.median(space.distance(targets.i, targets.j)) if targets.count else 1.0
                self.margin_ = float(typical) if typical > 0 else 1.0
            else:
                self.margin_ = float(self.margin)
            schedule = Schedule(
                self.margin_,
                self.push_weight,
                self.max_iter,
                self.max_outer,
                self.slack * self.margin_,
                self.prior_strength,
                self.impostors,
            )
            blocks, self.n_iter_, self.loss_ = _fit_blocks(
                X, labels, targets, initial, self.block_sizes_, schedule
            )
        self.L_ = _assemble(blocks, self.block_sizes_)
        return self

    def _initial_blocks(self, n_features: int) -> list[np.ndarray]:
        if self.init is None:
            return [np.eye(s) for s in self.block_sizes_]
        L0 = initial_map(self.init, n_features)
        if L0.shape != (n_features, n_features) or np.any(L0 < 0):
            raise InputError(f"init must be a non-negative ({n_features}, {n_features}) map")
        return [L0[sl, sl].copy() for sl in block_slices(self.block_sizes_)]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        params = super().get_params(deep=False)
        params["init"] = None  # a fit-time starting point, not part of the metric
        return params

    def transform(self, X: Any) -> np.ndarray:
        """Map descriptors: L x (each block stays a histogram)."""
        self._check_fitted()
        return as_descriptors(X, "X", self.n_features_) @ self.L_.T

    def _pairwise(self, A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
        return chi2_distances(A @ self.L_.T, B @ self.L_.T)

    def _prepare(self, B: np.ndarray) -> np.ndarray:
        return B @ self.L_.T

    def _prepared_pairwise(self, A: np.ndarray, prepared: np.ndarray) -> np.ndarray:
        return chi2_distances(A @ self.L_.T, prepared)

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"L": self.L_, "margin": np.array([self.margin_])}

    def _restore(self, arrays: dict[str, np.ndarray]) -> None:
        L = arrays["L"]
        K = self.n_features_
        if L.shape != (K, K):
            raise InputError(f"L must have shape ({K}, {K}), got {L.shape}")
        mask = _assemble([np.ones((s, s)) for s in self.block_sizes], self.block_sizes) > 0
        if np.any(L[~mask] != 0) or np.any(L < 0) or not np.allclose(L.sum(axis=0), 1.0):
            raise InputError("L is not block-diagonal and column-stochastic")
        margin = arrays["margin"]
        if margin.shape != (1,) or not margin[0] > 0:
            raise InputError("margin must be one positive number")
        self.L_ = L
        self.margin_ = float(margin[0])


def _assemble(blocks: list[np.ndarray], sizes: tuple[int, ...]) -> np.ndarray:
    K = sum(sizes)
    L = np.zeros((K, K))
    for sl, B in zip(block_slices(sizes), blocks, strict=True):
        L[sl, sl] = B
    return L


def chi2_space(Z: np.ndarray) -> SearchSpace:
    """χ² between rows of the histograms ``Z``, searched under H² (H² / 2 ≤ χ² ≤ H²)."""
    return SearchSpace(
        np.sqrt(np.maximum(Z, 0.0)), lambda i, j: _pair_chi2(Z, i, j), bound=2.0, oversample=2
    )


class _BlockProblem:
    """The χ²-LMNN loss over column-stochastic blocks as a function of their flat entries.

    ``prior_strength`` = s > 0 adds s · T · ‖B − B0‖² / ‖B0‖² over the blocks (T target
    pairs, B0 the normalised ``initial``), as `LMNN`'s ``prior_strength`` does.
    """

    def __init__(
        self,
        X: np.ndarray,
        initial: list[np.ndarray],
        sizes: tuple[int, ...],
        schedule: Schedule,
        count: int,
    ) -> None:
        self.X = X
        self.schedule = schedule
        self.slices = block_slices(sizes)
        self.shapes = [A.shape for A in initial]
        self.cuts = np.cumsum([0] + [A.size for A in initial])
        self.anchors = [_normalise_columns(A) for A in initial]
        self.penalty_scale = (
            schedule.prior_strength * count / sum(float(np.sum(A**2)) for A in self.anchors)
        )

    def unpack(self, flat: np.ndarray) -> list[np.ndarray]:
        cuts = self.cuts
        return [
            flat[a:b].reshape(s) for a, b, s in zip(cuts[:-1], cuts[1:], self.shapes, strict=True)
        ]

    def mapped(self, blocks: list[np.ndarray]) -> np.ndarray:
        X = self.X
        return np.ascontiguousarray(
            np.concatenate(
                [X[:, sl] @ B.T for sl, B in zip(self.slices, blocks, strict=True)], axis=1
            )
        )

    def objective(self, flat: np.ndarray, triplets: TripletSet) -> tuple[float, np.ndarray]:
        X, penalty_scale = self.X, self.penalty_scale
        raw = self.unpack(flat)
        blocks = [_normalise_columns(M) for M in raw]
        Z = self.mapped(blocks)
        d = _pair_chi2(Z, triplets.a, triplets.b)
        loss, w, _ = triplets.weights(d, self.schedule.margin, self.schedule.push_weight)
        grad_z = _pair_chi2_gradient(Z, triplets.a, triplets.b, w)
        grads = []
        for sl, M, B, B0 in zip(self.slices, raw, blocks, self.anchors, strict=True):
            G = grad_z[:, sl].T @ X[:, sl]  # ∂loss/∂B
            if penalty_scale > 0:
                loss += penalty_scale * float(np.sum((B - B0) ** 2))
                G = G + 2.0 * penalty_scale * (B - B0)
            colsum = np.maximum(M.sum(axis=0, keepdims=True), 1e-12)
            excess = colsum - 1.0
            loss += _SCALE_PENALTY * float(np.sum(excess**2))
            grad = (G - np.sum(B * G, axis=0, keepdims=True)) / colsum
            grads.append((grad + 2.0 * _SCALE_PENALTY * excess).ravel())
        return loss, np.concatenate(grads)


def _fit_blocks(
    X: np.ndarray,
    labels: Labels,
    targets: Targets,
    initial: list[np.ndarray],
    sizes: tuple[int, ...],
    schedule: Schedule,
) -> tuple[list[np.ndarray], int, float]:
    """Minimise the χ²-LMNN loss over the column-stochastic blocks, from ``initial``.

    Candidate impostors: each anchor's ``schedule.impostors`` nearest differently-labelled
    examples within ``margin + slack`` of its targets, re-found after every round.
    """
    n = len(X)
    if targets.count == 0:
        return initial, 0, 0.0
    problem = _BlockProblem(X, initial, sizes, schedule, targets.count)
    unpack, mapped, objective = problem.unpack, problem.mapped, problem.objective
    margin, slack, impostors = schedule.margin, schedule.slack, schedule.impostors
    max_iter, max_outer = schedule.max_iter, schedule.max_outer

    def candidates(flat: np.ndarray) -> tuple[TripletSet, np.ndarray, SearchSpace]:
        space = chi2_space(mapped([_normalise_columns(M) for M in unpack(flat)]))
        d_target = space.distance(targets.i, targets.j)
        p, imp = impostor_triplets(space, labels, targets, d_target + margin + slack, impostors)
        weights = triplet_weights(labels, targets, p, imp)
        return TripletSet(targets, p, imp, n, weights), d_target, space

    iterations, loss = 0, np.nan
    flat0 = np.concatenate([A.ravel() for A in initial])
    bounds = [(0.0, None)] * len(flat0)
    triplets, _, _ = candidates(flat0)
    for _ in range(max_outer):
        result = minimize(
            objective,
            flat0,
            args=(triplets,),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": max_iter},
        )
        flat0 = result.x
        iterations += int(result.nit)
        loss = float(result.fun)
        following, d_target, space = candidates(flat0)
        d_now = space.distance(targets.i[following.p], following.imp)
        violating = d_now < d_target[following.p] + margin
        if triplets.contains(following.p[violating], following.imp[violating]):
            break
        triplets = following
    return [_normalise_columns(M) for M in unpack(flat0)], iterations, loss
