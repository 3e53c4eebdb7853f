"""Similarity labels without an N×N matrix: relation groups plus (i, j, y) pairs.

A lifetime of data is too big for a dense Y (50,000 scenes: 20 GB).  `Labels` states the
same information sparsely:

* ``groups[i]`` ≥ 0 puts scene i in a relation group: two grouped scenes are similar when
  their groups are equal and dissimilar otherwise (the relation classes of a dataset);
  −1 means no group;
* explicit pairs (a, b, y), a < b, y ∈ {0, 1} (a teacher's answers, their implications),
  which override what the groups say about that pair;
* optionally a weight per explicit pair (``w``, > 0; grouped pairs weigh 1): how much the
  pair counts in a fit's loss (`teachbot.metrics.triplets`), so that a label the robot paid
  dearly for (a teacher's score of its own placement) can outweigh a dataset label.  With
  no weights (``w`` is None) every pair weighs 1 and the fits are exactly the unweighted ones.

Every other pair is missing.  Every metric's ``fit`` accepts a `Labels` or a dense Y
(`as_labels`); a dense Y that is a partition becomes groups, anything else pairs.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from teachbot.errors import InputError


@dataclass(frozen=True)
class Labels:
    """Labels of ``n`` examples: groups and explicit pairs (see the module docstring).

    Build with `Labels.create` (which checks and sorts); the arrays are then read-only
    views the fit shares.
    """

    n: int
    groups: np.ndarray  # (n,) int64, −1 = no group
    a: np.ndarray  # (m,) int64, a < b, sorted by a * n + b, no repeats
    b: np.ndarray
    y: np.ndarray  # (m,) int8, 0 / 1
    w: np.ndarray | None = None  # (m,) float64 > 0, the pairs' weights; None: all 1

    @classmethod
    def create(
        cls,
        n: int,
        groups: Sequence[int] | np.ndarray | None = None,
        pairs: Iterable[tuple[int, int, int]] | np.ndarray | None = None,
        weights: Sequence[float] | np.ndarray | None = None,
    ) -> Labels:
        """Checked labels; a pair stated twice keeps its last value; i == j pairs are dropped.

        ``weights``: one per row of ``pairs`` (positive, finite), or None for all 1.

        Raises
        ------
        InputError
            Indices outside 0..n−1, labels other than 0 / 1, groups of the wrong length,
            weights that are not one positive number per pair.
        """
        n = int(n)
        if groups is None:
            g = np.full(n, -1, dtype=np.int64)
        else:
            g = np.asarray(groups, dtype=np.int64).copy()
            if g.shape != (n,):
                raise InputError(f"groups must have {n} entries, got shape {g.shape}")
            g[g < 0] = -1
        rows = np.zeros((0, 3), dtype=np.int64) if pairs is None else np.asarray(pairs)
        if rows.size == 0:
            rows = np.zeros((0, 3), dtype=np.int64)
        if rows.ndim != 2 or rows.shape[1] != 3:
            raise InputError(f"pairs must be (i, j, y) rows, got shape {rows.shape}")
        i, j, y = (rows[:, c].astype(np.int64) for c in range(3))
        w = None if weights is None else _checked_weights(weights, len(i))
        if len(i) and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n):
            raise InputError(f"a label pair names an example outside 0..{n - 1}")
        if not np.all((y == 0) | (y == 1)):
            raise InputError("a label is 1 (similar) or 0 (dissimilar)")
        keep = i != j
        i, j, y = i[keep], j[keep], y[keep]
        a, b = np.minimum(i, j), np.maximum(i, j)
        key = a * n + b
        # the last statement of a pair wins: unique over the reversed order
        _, first = np.unique(key[::-1], return_index=True)
        chosen = (len(key) - 1 - first)[np.argsort(key[::-1][first], kind="stable")]
        w = None if w is None else w[keep][chosen]
        return cls(n, g, a[chosen], b[chosen], y[chosen].astype(np.int8), w)

    @classmethod
    def from_relations(
        cls,
        relations: Sequence[str | None],
        pairs: Iterable[tuple[int, int, int]] | np.ndarray | None = None,
    ) -> Labels:
        """Groups from relation names (``None``: no group), plus explicit pairs."""
        names = sorted({r for r in relations if r is not None})
        code = {name: c for c, name in enumerate(names)}
        groups = [code[r] if r is not None else -1 for r in relations]
        return cls.create(len(relations), groups, pairs)

    @classmethod
    def from_dense(cls, Y: np.ndarray) -> Labels:
        """The labels of a checked dense Y (1 / 0 / NaN; the diagonal is ignored).

        A Y that is a partition of the labelled examples (complete among them, equal rows
        for similar examples, examples with no label at all left out) becomes groups;
        any other Y becomes explicit pairs (the upper triangle).
        """
        n = len(Y)
        off = ~np.eye(n, dtype=bool)
        known = ~np.isnan(Y) & off
        labelled = known.any(axis=1)
        idx = np.flatnonzero(labelled)
        sub_known = known[np.ix_(idx, idx)] | ~off[np.ix_(idx, idx)]
        if len(idx) and sub_known.all():
            similar = (Y[np.ix_(idx, idx)] == 1) | ~off[np.ix_(idx, idx)]
            first = np.argmax(similar, axis=1)
            if np.array_equal(first[:, None] == first[None, :], similar):
                groups = np.full(n, -1, dtype=np.int64)
                groups[idx] = np.unique(first, return_inverse=True)[1]
                return cls.create(n, groups)
        a, b = np.nonzero(np.triu(known, k=1))
        return cls.create(n, None, np.column_stack([a, b, Y[a, b].astype(np.int64)]))

    # ------------------------------------------------------------------ reading

    @property
    def pair_count(self) -> int:
        """Explicit pairs."""
        return len(self.a)

    def labelled(self) -> np.ndarray:
        """(n,) bool: examples with a group or in an explicit pair."""
        mask = self.groups >= 0
        mask[self.a] = True
        mask[self.b] = True
        return mask

    def known_pairs(self) -> int:
        """How many pairs carry a label (grouped pairs plus explicit ones not among them)."""
        grouped = int(np.sum(self.groups >= 0))
        from_groups = grouped * (grouped - 1) // 2
        both = (self.groups[self.a] >= 0) & (self.groups[self.b] >= 0)
        return from_groups + int(np.sum(~both))

    @property
    def weighted(self) -> bool:
        """Whether the pairs carry weights (otherwise every pair weighs 1)."""
        return self.w is not None

    def pair_weights(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """The weights of pairs (i[t], j[t]): an explicit pair's weight, 1 for any other."""
        i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
        out = np.ones(len(i))
        if self.w is not None and self.pair_count:
            pos, hit = self._positions(i, j)
            out[hit] = self.w[pos[hit]]
        return out

    def weigh(self, examples: Sequence[int] | np.ndarray, weight: float) -> Labels:
        """These labels with ``weight`` on every explicit pair that touches one of ``examples``.

        The other pairs keep their weight (1 when there were none).
        """
        weight = float(_checked_weights([weight], 1)[0])
        touched = np.zeros(self.n, dtype=bool)
        touched[np.asarray(examples, dtype=np.int64)] = True
        w = np.ones(self.pair_count) if self.w is None else self.w.copy()
        w[touched[self.a] | touched[self.b]] = weight
        return Labels(self.n, self.groups, self.a, self.b, self.y, w)

    def _positions(self, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the pairs (i[t], j[t]) are among the explicit pairs, and whether they are."""
        key = np.minimum(i, j) * self.n + np.maximum(i, j)
        keys = self.a * self.n + self.b
        pos = np.minimum(np.searchsorted(keys, key), len(keys) - 1)
        return pos, keys[pos] == key

    def lookup(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """The labels of pairs (i[t], j[t]): 1.0, 0.0 or NaN (missing); i == j gives 1."""
        i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
        gi, gj = self.groups[i], self.groups[j]
        out = np.where((gi >= 0) & (gj >= 0), (gi == gj).astype(float), np.nan)
        if self.pair_count:
            pos, hit = self._positions(i, j)
            out[hit] = self.y[pos[hit]]
        out[i == j] = 1.0
        return out

    def partners(self, value: int) -> tuple[np.ndarray, np.ndarray]:
        """Both directions (i, j) of the explicit pairs with label ``value``."""
        sel = self.y == value
        a, b = self.a[sel], self.b[sel]
        return np.concatenate([a, b]), np.concatenate([b, a])

    def subset(self, indices: Sequence[int] | np.ndarray) -> Labels:
        """The labels among ``indices`` (distinct), renumbered 0..len−1 in that order."""
        indices = np.asarray(indices, dtype=np.int64)
        position = np.full(self.n, -1, dtype=np.int64)
        position[indices] = np.arange(len(indices))
        pa, pb = position[self.a], position[self.b]
        keep = (pa >= 0) & (pb >= 0)
        pairs = np.column_stack([pa[keep], pb[keep], self.y[keep].astype(np.int64)])
        weights = None if self.w is None else self.w[keep]
        return Labels.create(len(indices), self.groups[indices], pairs, weights)

    def to_dense(self) -> np.ndarray:
        """The N×N Y (1 / 0 / NaN, diagonal 1): for small problems and tests only."""
        g = self.groups
        grouped = g >= 0
        Y = np.where(grouped[:, None] & grouped[None, :], (g[:, None] == g[None, :]) * 1.0, np.nan)
        Y[self.a, self.b] = self.y
        Y[self.b, self.a] = self.y
        np.fill_diagonal(Y, 1.0)
        return Y


def _checked_weights(weights: Sequence[float] | np.ndarray, count: int) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    if w.shape != (count,):
        raise InputError(f"weights must have one entry per pair ({count}), got shape {w.shape}")
    if not np.all(np.isfinite(w) & (w > 0)):
        raise InputError("a pair's weight must be a positive finite number")
    return w


def as_labels(Y: object, n: int) -> Labels:
    """``Y`` (a `Labels` or a dense N×N 1 / 0 / NaN matrix) as `Labels` of ``n`` examples."""
    if isinstance(Y, Labels):
        if Y.n != n:
            raise InputError(f"the labels are for {Y.n} examples, X has {n}")
        return Y
    from teachbot.metrics.base import as_similarity

    return Labels.from_dense(as_similarity(Y, n))
