"""Fixed distances between descriptors (paper §7.A, DESIGN.md §5).

Euclidean over the whole descriptor; χ² over all bins (it is a sum over bins, so per block
summed is the same); Bhattacharyya, correlation, KL and JS per histogram block, summed, as
in the authors' released code.  Bhattacharyya and correlation follow OpenCV's
``compareHist`` (the released code's histogram comparisons), turned into distances:
Bhattacharyya ``sqrt(1 − Σ√(ab) / √(ā b̄ n²))`` and correlation ``1 − r``.

KL and JS read each block as a distribution smoothed by ``EPS`` (added to every bin,
renormalised), the one guard against log 0 used throughout.  KL(query ‖ reference) is not
symmetric; the others are.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Self

import numba
import numpy as np

from teachbot.errors import InputError
from teachbot.metrics.base import Metric, as_descriptors, block_slices, infer_block_sizes

EPS = 1e-10
# Elements of an (a, b, K) temporary held at once by the broadcasting distances.
_CHUNK_ELEMENTS = 1 << 22


def _chunked(
    A: np.ndarray, B: np.ndarray, kernel: Callable[[np.ndarray, np.ndarray], np.ndarray]
) -> np.ndarray:
    """``kernel(A_chunk[:, None, :], B[None])`` summed over features, in bounded memory."""
    out = np.empty((len(A), len(B)))
    rows = max(1, _CHUNK_ELEMENTS // max(1, B.shape[0] * B.shape[1]))
    for start in range(0, len(A), rows):
        out[start : start + rows] = kernel(A[start : start + rows, None, :], B[None, :, :])
    return out


def euclidean_distances(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Euclidean distance, exact zero between equal rows."""
    sq = (
        np.einsum("ij,ij->i", A, A)[:, None]
        + np.einsum("ij,ij->i", B, B)[None, :]
        - 2.0 * (A @ B.T)
    )
    d = np.sqrt(np.maximum(sq, 0.0))
    # The Gram trick loses precision for near-equal rows; recompute those exactly.
    close = sq < 1e-8 * (1.0 + np.abs(np.einsum("ij,ij->i", A, A))[:, None])
    if np.any(close):
        ii, jj = np.nonzero(close)
        d[ii, jj] = np.sqrt(np.sum((A[ii] - B[jj]) ** 2, axis=1))
    return d


@numba.njit(cache=True)
def _chi2_all_pairs(A: np.ndarray, B: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    out = np.empty((A.shape[0], B.shape[0]))
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            total = 0.0
            for f in range(A.shape[1]):
                s = A[i, f] + B[j, f]
                if s > 0.0:
                    t = A[i, f] - B[j, f]
                    total += t * t / s
            out[i, j] = 0.5 * total
    return out


def chi2_distances(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """χ²(a, b) = ½ Σ (a − b)² / (a + b), bins with a + b = 0 contribute 0."""
    return _chi2_all_pairs(
        np.ascontiguousarray(A, dtype=np.float64), np.ascontiguousarray(B, dtype=np.float64)
    )


def smooth_blocks(A: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
    """Every block as a distribution: ``(a + EPS) / Σ (a + EPS)``."""
    out = np.empty_like(A)
    for sl in block_slices(blocks):
        part = A[:, sl] + EPS
        out[:, sl] = part / part.sum(axis=1, keepdims=True)
    return out


def kl_distances(A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
    """Σ_blocks KL(a ‖ b) of the smoothed blocks (a from A, b from B)."""
    P, Q = smooth_blocks(A, blocks), smooth_blocks(B, blocks)
    d = np.sum(P * np.log(P), axis=1)[:, None] - P @ np.log(Q).T
    return np.maximum(d, 0.0)


def _js_kernel(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    m = 0.5 * (p + q)
    return 0.5 * np.sum(p * np.log(p / m) + q * np.log(q / m), axis=-1)


def js_distances(A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
    """Σ_blocks Jensen–Shannon divergence of the smoothed blocks (natural log)."""
    d = _chunked(smooth_blocks(A, blocks), smooth_blocks(B, blocks), _js_kernel)
    return np.maximum(d, 0.0)


def bhattacharyya_distances(A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
    """Σ_blocks √(1 − Σ √(a b) / √(ā b̄ n²)) (OpenCV's HISTCMP_BHATTACHARYYA)."""
    total = np.zeros((len(A), len(B)))
    for sl in block_slices(blocks):
        a, b = A[:, sl], B[:, sl]
        n = a.shape[1]
        norm = np.sqrt(np.outer(a.mean(axis=1), b.mean(axis=1))) * n
        coefficient = np.sqrt(np.maximum(a, 0.0)) @ np.sqrt(np.maximum(b, 0.0)).T
        ratio = np.where(norm > 0, coefficient / np.where(norm > 0, norm, 1.0), 0.0)
        total += np.sqrt(np.clip(1.0 - ratio, 0.0, None))
    # Equal rows must be at distance 0 despite rounding in the products above.
    return np.where(total < 1e-7, 0.0, total)


def correlation_distances(A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
    """Σ_blocks (1 − Pearson r), r of two flat blocks = 1 if both flat, else 0."""
    total = np.zeros((len(A), len(B)))
    for sl in block_slices(blocks):
        a = A[:, sl] - A[:, sl].mean(axis=1, keepdims=True)
        b = B[:, sl] - B[:, sl].mean(axis=1, keepdims=True)
        na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
        denom = np.outer(na, nb)
        r = np.where(denom > 0, (a @ b.T) / np.where(denom > 0, denom, 1.0), 0.0)
        both_flat = np.outer(na == 0, nb == 0)
        r = np.where(both_flat, 1.0, np.clip(r, -1.0, 1.0))
        total += 1.0 - r
    return np.where(total < 1e-12, 0.0, total)


_DISTANCES: dict[str, Callable[..., np.ndarray]] = {
    "euclidean": lambda A, B, blocks: euclidean_distances(A, B),
    "kl": kl_distances,
    "correlation": correlation_distances,
    "chi2": lambda A, B, blocks: chi2_distances(A, B),
    "bhattacharyya": bhattacharyya_distances,
    "js": js_distances,
}
BASELINE_NAMES: tuple[str, ...] = tuple(_DISTANCES)


class Baseline(Metric):
    """A fixed distance; ``fit`` only records the descriptor blocks.

    Parameters
    ----------
    kind : str
        One of ``BASELINE_NAMES``.
    blocks : sequence of int, optional
        Histogram block sizes; by default those of the descriptor preset of that length
        (39 → 18, 18, 3), else one block.
    """

    _needs_fit = False

    def __init__(self, kind: str = "euclidean", blocks: Any = None) -> None:
        self.kind = kind
        self.blocks = blocks

    @property
    def name(self) -> str:  # type: ignore[override]
        return self.kind

    @property
    def symmetric(self) -> bool:  # type: ignore[override]
        return self.kind != "kl"

    def _distance(self) -> Callable[..., np.ndarray]:
        try:
            return _DISTANCES[self.kind]
        except KeyError:
            raise InputError(
                f"unknown baseline '{self.kind}' (known: {', '.join(BASELINE_NAMES)})"
            ) from None

    def fit(self, X: Any, Y: Any = None, objects: Any = None) -> Self:
        """Record the descriptor blocks of ``X``; ``Y`` and ``objects`` are ignored.

        Returns ``self``.
        """
        self._distance()
        X = as_descriptors(X)
        self.block_sizes_ = infer_block_sizes(X.shape[1], self.blocks)
        return self

    def _blocks_for(self, dim: int) -> tuple[int, ...]:
        if self.block_sizes is not None:
            return self.block_sizes
        return infer_block_sizes(dim, self.blocks)

    def _pairwise(self, A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
        return self._distance()(A, B, blocks)


def baseline(name: str, **params: Any) -> Baseline:
    """The fixed distance ``name`` (``euclidean``, ``kl``, ``correlation``, ``chi2``,
    ``bhattacharyya``, ``js``) with the common metric interface."""
    if name not in _DISTANCES:
        raise InputError(f"unknown baseline '{name}' (known: {', '.join(BASELINE_NAMES)})")
    return Baseline(kind=name, **params)
