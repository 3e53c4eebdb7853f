"""Exact nearest-neighbour search in blocks: bounded memory, no full distance matrix.

Metric learning needs, for every example, its few nearest similar examples (targets) and
its nearest differently-labelled ones (impostors) in the current map.  Descriptors have
39 values, where trees prune little; a blocked brute force (one matrix product per block of
queries, in float32, then the chosen pairs' distances again in float64) is exact and
runs at BLAS speed, with at most `BLOCK_ELEMENTS` distances in memory at once.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: Distances held at once (float32): 2**22 is 16 MB per block.
BLOCK_ELEMENTS = 1 << 22

#: ``forbid(start, stop)``: (stop − start, len R) bool, True where query start + r may
#: not pair with that reference row.
Forbid = Callable[[int, int], np.ndarray]


def nearest_pairs(
    Q: np.ndarray,
    R: np.ndarray,
    k: int,
    *,
    radius: np.ndarray | None = None,
    exclude: np.ndarray | None = None,
    forbid: Forbid | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Up to ``k`` nearest rows of ``R`` for each row of ``Q`` (squared Euclidean).

    Parameters
    ----------
    Q : (nq, D) array
    R : (nr, D) array
    k : int
    radius : (nq,) array, optional
        Only rows closer than ``radius[q]`` (squared distance).
    exclude : (nq,) int array, optional
        A row of ``R`` each query skips (itself, when ``Q`` is ``R``); −1 for none.
    forbid : callable, optional
        Pairs that may not be returned (see `Forbid`).

    Returns
    -------
    q, r, d2 : flat arrays, sorted by query then distance (ties: lower ``r`` first);
        ``d2`` recomputed in float64.
    """
    nq, nr = len(Q), len(R)
    empty = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    if nq == 0 or nr == 0 or k < 1:
        return empty
    Q32, R32 = Q.astype(np.float32), R.astype(np.float32)
    sq_r = np.einsum("ij,ij->i", R32, R32)
    if radius is not None:
        # float32 screening with room for its rounding; the float64 check decides below
        scale = float(np.max(sq_r)) + float(np.max(np.einsum("ij,ij->i", Q32, Q32)))
        screen = (radius * (1 + 1e-4) + 1e-5 * scale).astype(np.float32)
    step = max(1, BLOCK_ELEMENTS // nr)
    sq_q = np.einsum("ij,ij->i", Q32, Q32)
    qs, rs = [], []
    for start in range(0, nq, step):
        stop = min(nq, start + step)
        D = Q32[start:stop] @ R32.T  # in place from here: no block-sized temporaries
        D *= -2.0
        D += sq_r[None, :]
        D += sq_q[start:stop, None]
        if forbid is not None:
            D[forbid(start, stop)] = np.inf
        if exclude is not None:
            rows = np.flatnonzero(exclude[start:stop] >= 0)
            D[rows, exclude[start:stop][rows]] = np.inf
        if radius is None and forbid is None and nr - (exclude is not None) >= k:
            few = np.zeros(stop - start, dtype=bool)  # every row has k candidates
        else:
            hits = np.isfinite(D) if radius is None else D < screen[start:stop, None]
            few = np.count_nonzero(hits, axis=1) <= k
        if np.any(few):
            a, b = np.nonzero(hits[few])
            qs.append(np.flatnonzero(few)[a] + start)
            rs.append(b)
        many = np.flatnonzero(~few)
        if len(many) == len(D):
            part = np.argpartition(D, k - 1, axis=1)[:, :k]
        elif len(many):
            part = np.argpartition(D[many], k - 1, axis=1)[:, :k]
        if len(many):
            qs.append(np.repeat(many + start, k))
            rs.append(part.ravel())
    q = np.concatenate(qs).astype(np.int64)
    r = np.concatenate(rs).astype(np.int64)
    diff = Q[q] - R[r]
    d2 = np.einsum("ij,ij->i", diff, diff)
    if radius is not None:
        inside = d2 < radius[q]
        q, r, d2 = q[inside], r[inside], d2[inside]
    order = np.lexsort((r, d2, q))
    return q[order], r[order], d2[order]


def first_per_row(rows: np.ndarray, k: int) -> np.ndarray:
    """Mask keeping the first ``k`` entries of each run of equal values in sorted ``rows``."""
    if len(rows) == 0:
        return np.zeros(0, dtype=bool)
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    run_start = np.repeat(starts, np.diff(np.r_[starts, len(rows)]))
    return (np.arange(len(rows)) - run_start) < k
