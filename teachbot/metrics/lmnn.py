"""LMNN: a linear map L learned from similarity labels (Weinberger & Saul 2009; paper §5).

d(x, y) = |L x − L y|.  The objective (`teachbot.metrics.triplets`) is minimised over L
with L-BFGS on a fixed set of candidate impostor triplets; targets are found once, in the
starting map, and the candidates (each anchor's nearest differently-labelled examples
within ``margin + slack`` of its targets) are re-found in the current map after every
round, until no triplet outside the set violates the margin.  No step builds an N×N
matrix: the labels are sparse (`teachbot.metrics.labels`) and neighbours come from a
blocked exact search, so a round costs about N · (k + impostors) pair distances.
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
    blas_single_thread,
    check_features,
    infer_block_sizes,
    prepare_features,
)
from teachbot.metrics.baselines import euclidean_distances
from teachbot.metrics.labels import Labels, as_labels
from teachbot.metrics.triplets import (
    IMPOSTORS,
    Targets,
    TripletSet,
    find_targets,
    impostor_triplets,
    object_codes,
    target_distances,
    triplet_weights,
    typical_target_distance,
)


def check_prior_strength(prior_strength: Any) -> None:
    """Raise `InputError` unless ``prior_strength`` is a non-negative number."""
    if not (isinstance(prior_strength, int | float) and prior_strength >= 0):
        raise InputError(f"prior_strength must be non-negative, got {prior_strength!r}")


#: Anchors per round of a large fit, and its rounds (see `LMNN`).  On 8,000 generated
#: scenes (held-out 5-NN success on 2,000 more): 3 rounds of 4,000 anchors 98.55 % in
#: 13 s, 8 rounds 98.35 % in 33 s (Euclidean 98.05 %).
BATCH = 4000
BATCH_ROUNDS = 3


def check_batch(batch: Any, rounds: Any = 1) -> None:
    """Raise `InputError` unless ``batch`` is None or positive and ``rounds`` positive."""
    if batch is not None and (not isinstance(batch, int | np.integer) or batch < 1):
        raise InputError(f"batch must be a positive integer or None, got {batch!r}")
    if not isinstance(rounds, int | np.integer) or rounds < 1:
        raise InputError(f"batch_rounds must be a positive integer, got {rounds!r}")


def check_lmnn_params(
    k: Any, margin: Any, push_weight: Any, max_iter: Any, max_outer: Any, impostors: Any = 1
) -> None:
    """Raise `InputError` for parameter values LMNN cannot use."""
    if not isinstance(k, int | np.integer) or k < 1:
        raise InputError(f"k (target neighbours) must be a positive integer, got {k!r}")
    if margin is not None and not (isinstance(margin, int | float) and margin > 0):
        raise InputError(f"margin must be positive, got {margin!r}")
    if not (isinstance(push_weight, int | float) and push_weight >= 0):
        raise InputError(f"push_weight must be non-negative, got {push_weight!r}")
    counts = (("max_iter", max_iter), ("max_outer", max_outer), ("impostors", impostors))
    for label, value in counts:
        if not isinstance(value, int | np.integer) or value < 1:
            raise InputError(f"{label} must be a positive integer, got {value!r}")


class LMNN(Metric):
    """Large-margin nearest-neighbour metric learned from similarity labels.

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
    impostors : int
        Candidate impostors per example: its nearest differently-labelled examples in the
        current map (re-found every round).
    batch : int or None
        Anchors per round: above this many examples, each round optimises the triplets of
        a new seeded random sample of ``batch`` anchors (their impostors searched among all
        examples), so a round's cost stops growing with N; ``None``: every anchor, every
        round (and rounds end early once no triplet outside the set violates the margin).
    batch_rounds : int
        Rounds of a fit with sampled anchors (at most ``max_outer``).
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
    features : {"raw", "sqrt"}
        What L maps: the descriptor x, or √x element-wise (`teachbot.metrics.base.FEATURES`:
        started at the identity, d is then the Hellinger distance of the histograms, and
        the map learns from there).  d(x, y) = |L f(x) − L f(y)|, f the chosen features.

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
        impostors: int = IMPOSTORS,
        batch: int | None = BATCH,
        batch_rounds: int = BATCH_ROUNDS,
        blocks: Any = None,
        init: Any = None,
        prior_strength: float = 0.0,
        features: str = "raw",
    ) -> None:
        self.k = k
        self.margin = margin
        self.push_weight = push_weight
        self.max_iter = max_iter
        self.max_outer = max_outer
        self.slack = slack
        self.impostors = impostors
        self.batch = batch
        self.batch_rounds = batch_rounds
        self.blocks = blocks
        self.init = init
        self.prior_strength = prior_strength
        self.features = features

    def fit(self, X: Any, Y: Any, objects: Any = None) -> Self:
        """Learn L from descriptors ``X`` (N×K) and labels ``Y``.

        ``Y``: `teachbot.metrics.labels.Labels` (groups and pairs, never N×N), or for small
        problems a dense N×N matrix of 1 / 0 / NaN.  ``objects``: the objects of each
        example (`teachbot.metrics.triplets.object_codes`, e.g. a scene's two model
        families); given, the target neighbours are chosen among similar examples of
        other objects (`find_targets`), so the pull teaches the relation across objects.

        Returns
        -------
        self
        """
        check_lmnn_params(
            self.k, self.margin, self.push_weight, self.max_iter, self.max_outer, self.impostors
        )
        check_prior_strength(self.prior_strength)
        check_batch(self.batch, self.batch_rounds)
        check_same_features(self.init, self.features)
        X = prepare_features(as_descriptors(X), self.features)
        labels = as_labels(Y, len(X))
        codes = None if objects is None else object_codes(objects, len(X))
        self.block_sizes_ = infer_block_sizes(X.shape[1], self.blocks)
        with blas_single_thread():
            if self.init is None:
                targets = find_targets(X, labels, self.k, codes)
                L0 = np.eye(X.shape[1]) / np.sqrt(typical_target_distance(X, targets))
            else:
                L0 = initial_map(self.init, X.shape[1])
                targets = find_targets(X @ L0.T, labels, self.k, codes)
            schedule = Schedule(
                self.margin,
                self.push_weight,
                self.max_iter,
                self.max_outer,
                self.slack,
                self.prior_strength,
                self.impostors,
                self.batch,
                self.batch_rounds,
            )
            self.L_, self.n_iter_, self.loss_ = fit_linear_lmnn(X, labels, targets, L0, schedule)
        return self

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        params = super().get_params(deep=False)
        params["init"] = None  # a fit-time starting point, not part of the metric
        return params

    def transform(self, X: Any) -> np.ndarray:
        """Map descriptors into the learned space: L f(x) (f: ``features``)."""
        self._check_fitted()
        return prepare_features(as_descriptors(X, "X", self.n_features_), self.features) @ self.L_.T

    def _pairwise(self, A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
        return euclidean_distances(self.transform(A), self.transform(B))

    def _prepare(self, B: np.ndarray) -> np.ndarray:
        return self.transform(B)

    def _prepared_pairwise(self, A: np.ndarray, prepared: np.ndarray) -> np.ndarray:
        return euclidean_distances(self.transform(A), prepared)

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"L": self.L_}

    def _restore(self, arrays: dict[str, np.ndarray]) -> None:
        L = arrays["L"]
        K = self.n_features_
        if L.ndim != 2 or L.shape[1] != K or not 1 <= L.shape[0] <= K:
            raise InputError(f"L must have shape (≤{K}, {K}), got {L.shape}")
        self.L_ = L


def check_same_features(start: Any, features: str) -> None:
    """Raise `InputError` unless a fitted starting metric maps the same ``features``.

    ``start``: ``None``, an array (taken to be a map of these features) or a fitted metric
    (its ``features``; metrics from before the parameter existed map the raw descriptor).
    """
    check_features(features)
    if start is None or isinstance(start, np.ndarray | list | tuple):
        return
    theirs = getattr(start, "features", "raw")
    if theirs != features:
        raise InputError(
            f"the starting metric maps features={theirs!r}, this one features={features!r}"
        )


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

    ``prior_strength`` = s > 0 adds s · T · ‖L − L0‖² / ‖L0‖² (T target pairs of the
    round), a pull of the map towards where it started; ``impostors``: candidate impostors
    per example; ``batch``: anchors per round and ``batch_rounds`` the rounds of a fit with
    sampled anchors (see `LMNN`; χ²-LMNN uses neither).
    """

    margin: float
    push_weight: float
    max_iter: int
    max_outer: int
    slack: float
    prior_strength: float = 0.0
    impostors: int = IMPOSTORS
    batch: int | None = None
    batch_rounds: int = BATCH_ROUNDS


def fit_linear_lmnn(
    X: np.ndarray, labels: Labels, targets: Targets, L0: np.ndarray, schedule: Schedule
) -> tuple[np.ndarray, int, float]:
    """Minimise the LMNN loss over a linear map, starting from ``L0``.

    ``schedule``: the loss's settings and the budget, with ``prior_strength`` (a pull of L
    towards where it started) and ``batch`` (anchors per round); see `Schedule`, `LMNN`.

    Returns
    -------
    L, iterations, loss
    """
    margin, max_iter, max_outer = schedule.margin, schedule.max_iter, schedule.max_outer
    batch = schedule.batch
    L = L0.copy()
    shape = L.shape
    iterations = 0
    loss = np.nan
    if targets.count == 0:
        return L, 0, 0.0
    anchors = np.unique(targets.i)
    sampled = batch is not None and len(anchors) > batch
    if sampled:
        max_outer = min(max_outer, schedule.batch_rounds)
    rng = np.random.default_rng(0)

    def round_targets() -> Targets:
        if not sampled:
            return targets
        keep = np.isin(targets.i, rng.choice(anchors, batch, replace=False))
        return targets.select(keep)

    scale = schedule.prior_strength / max(float(np.sum(L0**2)), 1e-300)
    tg = round_targets()
    rows, triplets = _candidates(X, labels, L, tg, schedule)
    for round_number in range(max_outer):
        result = minimize(
            _objective,
            L.ravel(),
            args=(triplets, X[rows], scale * tg.count, L0, schedule),
            jac=True,
            method="L-BFGS-B",
            options={"maxiter": max_iter},
        )
        L = result.x.reshape(shape)
        iterations += int(result.nit)
        loss = float(result.fun)
        if sampled:
            if round_number + 1 < max_outer:
                tg = round_targets()
                rows, triplets = _candidates(X, labels, L, tg, schedule)
            continue
        # Done when no triplet outside the candidate set violates the margin now; the
        # same search (with slack) gives the next round's candidates otherwise.
        following_rows, following = _candidates(X, labels, L, tg, schedule)
        Z = X[following_rows] @ L.T
        d = following.weights_distances(Z)
        violating = d[following.impostor_pos] < d[following.target_pos][following.p] + margin
        n = len(X)
        now = following.p[violating] * n + following_rows[following.imp[violating]]
        same = bool(np.all(np.isin(now, triplets.p * n + rows[triplets.imp])))
        rows, triplets = following_rows, following
        if same:
            break
    return L, iterations, loss


def _candidates(
    X: np.ndarray, labels: Labels, L: np.ndarray, tg: Targets, schedule: Schedule
) -> tuple[np.ndarray, TripletSet]:
    """The rows the round's triplets touch, and the triplets in those rows' numbering."""
    Z = X @ L.T
    reach = target_distances(Z, tg) + schedule.margin + schedule.slack
    p, imp = impostor_triplets(Z, labels, tg, reach, schedule.impostors)
    rows = np.unique(np.concatenate([tg.i, tg.j, imp]))
    local = Targets(np.searchsorted(rows, tg.i), np.searchsorted(rows, tg.j), tg.w)
    weights = triplet_weights(labels, tg, p, imp)
    return rows, TripletSet(local, p, np.searchsorted(rows, imp), len(rows), weights)


def _objective(
    flat: np.ndarray,
    triplets: TripletSet,
    Xr: np.ndarray,
    penalty: float,
    L0: np.ndarray,
    schedule: Schedule,
) -> tuple[float, np.ndarray]:
    """The round's loss at the map ``flat`` and its gradient, plus the pull towards ``L0``."""
    M = flat.reshape(L0.shape)
    loss, grad_z = triplets.euclidean(Xr @ M.T, schedule.margin, schedule.push_weight)
    grad = grad_z.T @ Xr
    if penalty > 0:
        change = M - L0
        loss += penalty * float(np.sum(change**2))
        grad = grad + 2.0 * penalty * change
    return loss, grad.ravel()
