"""The interface every metric shares (DESIGN.md §5, ARCHITECTURE.md §metrics).

A metric is a scikit-learn style estimator: the constructor only stores parameters,
``fit(X, Y)`` learns from descriptors ``X`` (N×K) and a similarity matrix ``Y`` (N×N of
1 / 0 / NaN = missing) and returns ``self``; learned attributes end in an underscore.
``pairwise(A, B)`` gives all distances, ``kneighbors`` the nearest rows of a reference set.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np
from sklearn.base import BaseEstimator

from teachbot.descriptor import PRESETS
from teachbot.errors import InputError


def as_descriptors(X: Any, what: str = "X", dim: int | None = None) -> np.ndarray:
    """``X`` as a finite float64 (N, K) array, or an `InputError` saying what is wrong."""
    array = np.asarray(X, dtype=np.float64)
    if array.ndim == 1 and dim is not None and array.shape[0] == dim:
        array = array[None, :]
    if array.ndim != 2:
        raise InputError(f"{what} must be a 2-D array of descriptors, got shape {array.shape}")
    if dim is not None and array.shape[1] != dim:
        raise InputError(f"{what} has {array.shape[1]} columns, the metric expects {dim}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{what} has non-finite values")
    return array


def as_similarity(Y: Any, n: int) -> np.ndarray:
    """``Y`` as an (n, n) float array of 1 / 0 / NaN (missing), symmetric in what it states."""
    array = np.asarray(Y, dtype=np.float64)
    if array.shape != (n, n):
        raise InputError(f"Y must be {n}×{n} for {n} examples, got shape {array.shape}")
    known = ~np.isnan(array)
    if not np.all((array[known] == 0) | (array[known] == 1)):
        raise InputError("Y may only hold 1 (similar), 0 (dissimilar) or NaN (missing)")
    return array


#: What the learned linear kinds (LMNN, GB-LMNN) learn on: ``"raw"`` the descriptor itself,
#: ``"sqrt"`` its element-wise square root.  Every block of the descriptor is a histogram,
#: so the Euclidean distance of square roots is the Hellinger distance of the blocks
#: (√(Σ_blocks H²)), close kin of Bhattacharyya, and a map started at the identity starts
#: from that distance instead of the Euclidean one.
FEATURES: tuple[str, ...] = ("raw", "sqrt")


def check_features(features: Any) -> None:
    """Raise `InputError` unless ``features`` is one of `FEATURES`."""
    if not isinstance(features, str) or features not in FEATURES:
        raise InputError(f"features must be one of {', '.join(FEATURES)}; got {features!r}")


def prepare_features(X: np.ndarray, features: str) -> np.ndarray:
    """``X`` as the learned map sees it: itself (``"raw"``) or its square root (``"sqrt"``).

    Raises
    ------
    InputError
        ``"sqrt"`` of a negative value (the descriptors are histograms, never negative).
    """
    check_features(features)
    if features == "raw":
        return X
    if np.any(X < 0):
        raise InputError("features='sqrt' needs non-negative descriptors (histograms)")
    return np.sqrt(X)


def infer_block_sizes(dim: int, blocks: Any = None) -> tuple[int, ...]:
    """Histogram blocks of a K-dimensional descriptor.

    Given ``blocks`` are checked to sum to ``dim``; otherwise the blocks of the descriptor
    preset of that size (39 → 18, 18, 3), or one block spanning everything.
    """
    if blocks is not None:
        try:
            sizes = tuple(int(b) for b in blocks)
        except (TypeError, ValueError):
            raise InputError(f"block sizes must be a list of integers, got {blocks!r}") from None
        if any(s < 1 for s in sizes) or sum(sizes) != dim:
            raise InputError(f"block sizes {list(sizes)} do not split {dim} descriptor values")
        return sizes
    for preset in PRESETS.values():
        if preset.size == dim:
            return tuple(preset.block_sizes)
    return (dim,)


def block_slices(block_sizes: tuple[int, ...]) -> list[slice]:
    """Slices of the consecutive blocks."""
    edges = np.concatenate([[0], np.cumsum(block_sizes)])
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]


#: Distances per block of `Metric.kneighbors` (float64: 2**23 is 64 MB).
_KNEIGHBORS_BLOCK = 1 << 23


@dataclass(frozen=True, eq=False)
class Reference:
    """Reference rows of `Metric.kneighbors`, prepared by one metric (`Metric.reference`).

    ``rows`` are what the metric compares queries with — for a learned map, the mapped
    descriptors — so querying a lifetime's database maps it once instead of per query.
    """

    metric: Metric
    dim: int
    rows: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)

    def extended(self, X_new: Any) -> Reference:
        """This reference with the rows ``X_new`` (descriptors) appended."""
        X_new = as_descriptors(X_new, "X_new", self.dim)
        added = self.metric._prepare(X_new)
        return Reference(self.metric, self.dim, np.concatenate([self.rows, added]))


class Metric(BaseEstimator):
    """Base class: pairwise distances, neighbour queries, saving.

    Subclasses set ``name`` (the kind, e.g. ``"lmnn"``), implement ``fit`` and
    ``_pairwise`` and, for saving, ``_arrays`` / ``_restore``.
    """

    name: ClassVar[str] = ""
    #: True when pairwise(A, A) is symmetric with a zero diagonal.
    symmetric: ClassVar[bool] = True
    #: False for metrics that can measure distances without fitting (the baselines).
    _needs_fit: ClassVar[bool] = True

    @property
    def block_sizes(self) -> tuple[int, ...] | None:
        """Descriptor blocks the metric was fitted for (``None`` before fitting)."""
        return getattr(self, "block_sizes_", None)

    @property
    def n_features_(self) -> int:
        sizes = self.block_sizes
        if sizes is None:
            raise AttributeError("the metric is not fitted")
        return int(sum(sizes))

    def _check_fitted(self) -> None:
        if self.block_sizes is None:
            raise RuntimeError(f"{type(self).__name__} is not fitted; call fit(X, Y) first")

    def _pairwise(self, A: np.ndarray, B: np.ndarray, blocks: tuple[int, ...]) -> np.ndarray:
        raise NotImplementedError

    def _blocks_for(self, dim: int) -> tuple[int, ...]:
        """Blocks to use for descriptors of size ``dim`` (learned metrics must be fitted)."""
        self._check_fitted()
        return self.block_sizes

    def pairwise(self, A: Any, B: Any = None) -> np.ndarray:
        """All distances between the rows of ``A`` and of ``B`` (default: ``A``).

        Returns
        -------
        (len A, len B) float64 array.
        """
        dim = self.n_features_ if self.block_sizes is not None else None
        A = as_descriptors(A, "A", dim)
        B = A if B is None else as_descriptors(B, "B", A.shape[1])
        return self._pairwise(A, B, self._blocks_for(A.shape[1]))

    def _prepare(self, B: np.ndarray) -> np.ndarray:
        """What `_prepared_pairwise` needs of reference rows ``B`` (default: ``B`` itself;
        metrics with a map: the mapped rows, so a reference set is mapped once)."""
        return B

    def _prepared_pairwise(self, A: np.ndarray, prepared: np.ndarray) -> np.ndarray:
        """`pairwise` (A, B) from ``prepared`` = `_prepare` (B)."""
        return self._pairwise(A, prepared, self._blocks_for(A.shape[1]))

    def reference(self, X_ref: Any) -> Reference:
        """``X_ref`` prepared for many `kneighbors` queries (mapped once, not per query).

        Parameters
        ----------
        X_ref : (m, K) array

        Returns
        -------
        Reference
            Pass it to `kneighbors` instead of ``X_ref``; same results, less work.
        """
        dim = self.n_features_ if self.block_sizes is not None else None
        X_ref = as_descriptors(X_ref, "X_ref", dim)
        return Reference(self, X_ref.shape[1], self._prepare(X_ref))

    def kneighbors(
        self, X: Any, X_ref: Any, k: int, exclude_self: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest rows of ``X_ref`` for each row of ``X``.

        Parameters
        ----------
        X : (n, K) array
        X_ref : (m, K) array, or a `Reference` of this metric (`reference`)
        k : int
        exclude_self : bool
            ``X`` is ``X_ref`` itself: row i never returns itself.

        Returns
        -------
        distances, indices : (n, k) arrays, nearest first.
        """
        dim = self.n_features_ if self.block_sizes is not None else None
        if isinstance(X_ref, Reference):
            if X_ref.metric is not self:
                raise ValueError("the reference was prepared by another metric")
            X = as_descriptors(X, "X", X_ref.dim)
            prepared, m = X_ref.rows, len(X_ref)

            def distances_of(A: np.ndarray) -> np.ndarray:
                return self._prepared_pairwise(A, prepared)
        else:
            X = as_descriptors(X, "X", dim)
            X_ref = as_descriptors(X_ref, "X_ref", X.shape[1])
            m = len(X_ref)

            def distances_of(A: np.ndarray) -> np.ndarray:
                return self.pairwise(A, X_ref)

        n = len(X)
        if exclude_self and n != m:
            raise InputError("exclude_self needs X and X_ref to be the same rows")
        if not 1 <= k <= m - int(exclude_self):
            raise InputError(f"k must lie in 1..{m - int(exclude_self)}, got {k}")
        # rows in blocks: memory stays bounded however many queries there are
        step = max(1, _KNEIGHBORS_BLOCK // max(1, m))
        out_d, out_i = [], []
        for start in range(0, n, step):
            distances = distances_of(X[start : start + step])
            if exclude_self:
                rows = np.arange(len(distances))
                distances[rows, rows + start] = np.inf
            part = np.argpartition(distances, k - 1, axis=1)[:, :k]
            part_d = np.take_along_axis(distances, part, axis=1)
            order = np.lexsort((part, part_d), axis=1)  # ties: lower index first
            indices = np.take_along_axis(part, order, axis=1)
            out_d.append(np.take_along_axis(distances, indices, axis=1))
            out_i.append(indices)
        return np.concatenate(out_d), np.concatenate(out_i)

    # -- saving -----------------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        """Learned arrays to save (numeric only)."""
        return {}

    def _restore(self, arrays: dict[str, np.ndarray]) -> None:
        """Set learned attributes from validated arrays (raise InputError if inconsistent)."""

    def save(self, path: str | Path) -> Path:
        """Write the metric to ``path`` (npz, no pickle, with a JSON header)."""
        from teachbot.metrics.saving import save_metric

        return save_metric(self, path)

    def to_bytes(self) -> bytes:
        """The saved file's content."""
        from teachbot.metrics.saving import metric_to_bytes

        return metric_to_bytes(self)

    def fit(self, X: Any, Y: Any = None) -> Self:  # pragma: no cover - overridden
        raise NotImplementedError


def blas_single_thread():
    """Context manager: BLAS on one thread.

    The matrices of metric learning are small (hundreds × 39); multi-threaded BLAS on them
    is several times slower than one thread, worst on a busy machine.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")
