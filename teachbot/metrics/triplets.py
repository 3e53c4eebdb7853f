"""The LMNN objective on similarity labels, shared by LMNN, χ²-LMNN and GB-LMNN.

For each example i its *target neighbours* are the k nearest examples j with Y[i, j] = 1
(never i itself); its *impostors* for a target j are the examples l with Y[i, l] = 0 inside
the margin: d(i, l) < d(i, j) + margin.  Missing labels (NaN) are neither.  With d the
(squared) distance of the learned space, the loss is

    Σ_(i,j) d(i, j)  +  λ Σ_(i,j,l) [margin + d(i, j) − d(i, l)]_+

(Weinberger & Saul's μ = 0.5, scaled by 2: pull and push weigh the same for λ = 1).
The loss is linear in the pair distances once the active hinges are fixed, so every kind
of metric only needs the coefficient of each pair (`TripletSet.weights`) for its gradient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

# Bound on (target pairs × examples) booleans built at once when looking for impostors.
_MASK_ELEMENTS = 1 << 24


@dataclass(frozen=True)
class Targets:
    """Target-neighbour pairs (i[p], j[p]) and which examples are dissimilar."""

    i: np.ndarray
    j: np.ndarray
    dissimilar: np.ndarray  # (N, N) bool: Y == 0 off the diagonal

    @property
    def count(self) -> int:
        return len(self.i)


def find_targets(distances: np.ndarray, Y: np.ndarray, k: int) -> Targets:
    """The k nearest similar examples of each example under ``distances``.

    Examples with fewer than k similar ones get all they have; those with none get none.
    """
    n = len(Y)
    similar = Y == 1
    np.fill_diagonal(similar, False)
    dissimilar = Y == 0
    np.fill_diagonal(dissimilar, False)
    kk = max(1, min(k, n - 1))
    masked = np.where(similar, distances, np.inf)
    nearest = np.argpartition(masked, kk - 1, axis=1)[:, :kk] if n > kk else np.argsort(masked)
    rows = np.repeat(np.arange(n), nearest.shape[1])
    cols = nearest.ravel()
    keep = np.isfinite(masked[rows, cols])
    return Targets(i=rows[keep], j=cols[keep], dissimilar=dissimilar)


def candidate_triplets(
    distances: np.ndarray, targets: Targets, margin: float, slack: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Triplets (target pair p, impostor l) with d(i, l) < d(i, j) + margin + slack.

    Returns
    -------
    p, imp : int arrays; the triplet is (targets.i[p], targets.j[p], imp[·]).
    """
    n = distances.shape[0]
    thresholds = distances[targets.i, targets.j] + margin + slack
    step = max(1, _MASK_ELEMENTS // max(1, n))
    ps, ls = [], []
    for start in range(0, targets.count, step):
        i = targets.i[start : start + step]
        mask = targets.dissimilar[i] & (distances[i] < thresholds[start : start + step, None])
        p, imp = np.nonzero(mask)
        ps.append(p + start)
        ls.append(imp)
    if not ps:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    return np.concatenate(ps), np.concatenate(ls)


# Above this many examples pair weights are kept sparse instead of as a dense N×N matrix.
_DENSE_LIMIT = 2500


class TripletSet:
    """A fixed set of candidate triplets, evaluated many times by an optimiser.

    Distances are passed as a flat view of the (N, N) matrix (or any array indexed by
    ``a * N + b``), so one evaluation is a handful of gathers and bincounts.
    """

    def __init__(self, targets: Targets, p: np.ndarray, imp: np.ndarray, n: int) -> None:
        self.targets = targets
        self.n = n
        self.p = p
        self.imp = imp
        self.target_flat = targets.i * n + targets.j
        self.impostor_flat = targets.i[p] * n + imp

    def __len__(self) -> int:
        return len(self.p)

    def weights(
        self, d_target: np.ndarray, d_impostor: np.ndarray, margin: float, push_weight: float
    ) -> tuple[float, np.ndarray, np.ndarray, int]:
        """Loss and the coefficient of every pair it depends on.

        Returns
        -------
        loss, pair_flat, pair_weight, active
            The loss equals Σ pair_weight · d[pair_flat] + constant at the current hinges.
        """
        hinge = margin + d_target[self.p] - d_impostor
        on = hinge > 0
        per_target = np.bincount(self.p[on], minlength=self.targets.count)
        loss = float(d_target.sum() + push_weight * hinge[on].sum())
        flat = np.concatenate([self.target_flat, self.impostor_flat[on]])
        weight = np.concatenate(
            [1.0 + push_weight * per_target, np.full(int(on.sum()), -push_weight)]
        )
        return loss, flat, weight, int(on.sum())

    def loss_and_weights(
        self, d_flat: np.ndarray, margin: float, push_weight: float
    ) -> tuple[float, np.ndarray, np.ndarray, int]:
        """`weights` with the pair distances gathered from a flat (N·N) distance array."""
        return self.weights(
            d_flat[self.target_flat], d_flat[self.impostor_flat], margin, push_weight
        )

    def euclidean_gradient(self, Z: np.ndarray, flat: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """∂/∂Z of Σ w_ab |z_a − z_b|²: 2 (diag(W 1 + Wᵀ 1) − W − Wᵀ) Z."""
        n = self.n
        if n <= _DENSE_LIMIT:
            W = np.bincount(flat, weights=weight, minlength=n * n).reshape(n, n)
            W = W + W.T
        else:
            W = sp.coo_matrix((weight, (flat // n, flat % n)), shape=(n, n)).tocsr()
            W = W + W.T
        degree = np.asarray(W.sum(axis=1)).ravel()
        return 2.0 * (degree[:, None] * Z - W @ Z)


def squared_euclidean(Z: np.ndarray) -> np.ndarray:
    """All squared distances between the rows of Z (Gram form, clipped at 0)."""
    sq = np.einsum("ij,ij->i", Z, Z)
    return np.maximum(sq[:, None] + sq[None, :] - 2.0 * (Z @ Z.T), 0.0)


def typical_target_distance(distances: np.ndarray, targets: Targets) -> float:
    """Median distance of the target pairs (1 if there are none or it is 0)."""
    if targets.count == 0:
        return 1.0
    value = float(np.median(distances[targets.i, targets.j]))
    return value if value > 0 else 1.0
