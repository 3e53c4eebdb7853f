"""The LMNN objective on similarity labels, shared by LMNN, χ²-LMNN and GB-LMNN.

For each example i its *target neighbours* are the k nearest examples j labelled similar
(never i itself); its *impostors* for a target j are the examples l labelled dissimilar
inside the margin: d(i, l) < d(i, j) + margin.  Missing labels are neither.  With d the
(squared) distance of the learned space, the loss is

    Σ_(i,j) d(i, j)  +  λ Σ_(i,j,l) [margin + d(i, j) − d(i, l)]_+

(Weinberger & Saul's μ = 0.5, scaled by 2: pull and push weigh the same for λ = 1).
With weighted labels (`Labels.w`) a target pair's pull is multiplied by its weight and a
triplet's hinge by the product of the weights of its two pairs (i, j) and (i, l); without
weights every term weighs 1 and the arithmetic is exactly the unweighted one.
The loss is linear in the pair distances once the active hinges are fixed, so every kind
of metric only needs the coefficient of each pair (`TripletSet.weights`) for its gradient.

Nothing here is N×N.  Targets are found once per fit by nearest-neighbour search inside
each relation group plus the explicit similar pairs (`find_targets`); candidate impostors
are each anchor's ``impostors`` nearest differently-labelled examples within reach of its
targets in the current map (`impostor_triplets`), re-found between optimiser rounds.  The
cost of a round grows with the number of examples times the few pairs each one keeps.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from teachbot.metrics.labels import Labels
from teachbot.metrics.neighbours import first_per_row, nearest_pairs

#: Candidate impostors kept per anchor (its nearest differently-labelled examples).
IMPOSTORS = 50


@dataclass(frozen=True)
class Targets:
    """Target-neighbour pairs (i[p], j[p]), sorted by i; ``w``: their weights (None: all 1)."""

    i: np.ndarray
    j: np.ndarray
    w: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.i)

    def select(self, keep: np.ndarray) -> Targets:
        """The targets where ``keep`` (a boolean mask) holds."""
        return Targets(self.i[keep], self.j[keep], None if self.w is None else self.w[keep])


@dataclass(frozen=True)
class SearchSpace:
    """Where a metric's neighbours are searched, and its exact pair distances.

    Neighbours are searched by squared Euclidean distance between rows of ``points``;
    ``bound`` b states that distance(i, j) < r implies |p_i − p_j|² < b · r, so a radius
    search loses nothing; ``oversample`` × k candidates are re-ranked by the exact
    distance where the two orders differ.
    """

    points: np.ndarray
    distance: Callable[[np.ndarray, np.ndarray], np.ndarray]
    bound: float = 1.0
    oversample: int = 1

    @classmethod
    def euclidean(cls, Z: np.ndarray) -> SearchSpace:
        """The squared Euclidean distance of the rows of Z (searched exactly)."""
        return cls(Z, lambda i, j: _pair_d2(Z, i, j))


def _space(Z: np.ndarray | SearchSpace) -> SearchSpace:
    return Z if isinstance(Z, SearchSpace) else SearchSpace.euclidean(Z)


def _overrides(labels: Labels, value: int, same_group: bool) -> int:
    """Most explicit pairs of ``value`` any example has that contradict its groups."""
    ga, gb = labels.groups[labels.a], labels.groups[labels.b]
    both = (ga >= 0) & (gb >= 0)
    sel = (labels.y == value) & both & ((ga == gb) if same_group else (ga != gb))
    if not np.any(sel):
        return 0
    counts = np.bincount(labels.a[sel], minlength=labels.n) + np.bincount(
        labels.b[sel], minlength=labels.n
    )
    return int(counts.max())


def _pair_d2(Z: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    return _pair_sq(np.ascontiguousarray(Z), i.astype(np.int64), j.astype(np.int64))


def _keep_nearest(
    i: np.ndarray, j: np.ndarray, d: np.ndarray, k: int, later: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``k`` nearest distinct j of each i (sorted by i, then distance, then j).

    ``later`` (bool per pair): those pairs rank after every other pair of their i.
    """
    order = np.lexsort((j, d, i) if later is None else (j, d, later, i))
    i, j, d = i[order], j[order], d[order]
    if len(i):
        fresh = np.r_[True, (i[1:] != i[:-1]) | (j[1:] != j[:-1])]
        # duplicates of one (i, j) have equal d, so they sit next to each other
        i, j, d = i[fresh], j[fresh], d[fresh]
    keep = first_per_row(i, k)
    return i[keep], j[keep], d[keep]


def object_codes(objects: Iterable[Any], n: int) -> np.ndarray:
    """The objects of ``n`` examples as an (n, m) int array of codes (−1: unknown).

    ``objects``: one entry per example, each a name (any hashable) or a sequence of m names
    (e.g. the model families of a scene's reference and object); ``None`` is unknown.
    Equal names get equal codes.

    Raises
    ------
    InputError
        Not one entry per example, or entries of different lengths.
    """
    from teachbot.errors import InputError

    rows = [
        (entry,) if entry is None or isinstance(entry, str | int | np.integer) else tuple(entry)
        for entry in objects
    ]
    if len(rows) != n or len({len(row) for row in rows}) > 1:
        raise InputError(f"objects must name the objects of each of the {n} examples alike")
    code: dict[object, int] = {}
    codes = [[-1 if o is None else code.setdefault(o, len(code)) for o in row] for row in rows]
    return np.array(codes, dtype=np.int64).reshape(n, len(rows[0]) if n else 1)


def _shares_objects(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(len A, len B) bool: rows of codes that name a common (known) object."""
    out = np.zeros((len(A), len(B)), dtype=bool)
    for a in range(A.shape[1]):
        for b in range(B.shape[1]):
            out |= (A[:, a, None] == B[None, :, b]) & (A[:, a, None] >= 0)
    return out


def _group_targets(
    Z: np.ndarray, members: np.ndarray, count: int, objects: np.ndarray | None, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-neighbour candidates (q, r) within one group, in ``members``' numbering.

    With ``objects``: the nearest members sharing no object with the query, and for a
    query with fewer than ``k`` of those, its nearest members of any objects as well.
    """
    points, own = Z[members], np.arange(len(members))
    if objects is None:
        q, r, _ = nearest_pairs(points, points, count, exclude=own)
        return q, r
    codes = objects[members]
    q, r, _ = nearest_pairs(
        points,
        points,
        count,
        exclude=own,
        forbid=lambda start, stop: _shares_objects(codes[start:stop], codes),
    )
    short = np.flatnonzero(np.bincount(q, minlength=len(members)) < k)
    if len(short):
        fq, fr, _ = nearest_pairs(points[short], points, count, exclude=short)
        q, r = np.concatenate([q, short[fq]]), np.concatenate([r, fr])
    return q, r


def find_targets(
    Z: np.ndarray | SearchSpace, labels: Labels, k: int, objects: np.ndarray | None = None
) -> Targets:
    """The k nearest similar examples of each example in the space of ``Z``.

    ``Z``: mapped points (squared Euclidean distance) or a `SearchSpace`.  Examples with
    fewer than k similar ones get all they have; those with none get none.

    ``objects`` (`object_codes`, (n, m)): the targets are the nearest similar examples
    that share no object with the example, so that the pull asks for the same relation
    between other objects rather than for the same objects; an example with fewer than k
    of those is given its nearest similar examples of any objects after them.  ``None``:
    the nearest similar examples, whatever their objects.
    """
    space = _space(Z)
    Z = space.points
    extra = _overrides(labels, 0, same_group=True) + (space.oversample - 1) * k
    parts_i, parts_j = [], []
    grouped = labels.groups >= 0
    for g in np.unique(labels.groups[grouped]):
        members = np.flatnonzero(labels.groups == g)
        q, r = _group_targets(Z, members, k + extra, objects, k)
        parts_i.append(members[q])
        parts_j.append(members[r])
    pi, pj = labels.partners(1)
    parts_i.append(pi)
    parts_j.append(pj)
    i, j = np.concatenate(parts_i), np.concatenate(parts_j)
    similar = labels.lookup(i, j) == 1
    i, j = i[similar], j[similar]
    later = None
    if objects is not None:
        later = np.any(_pair_shares(objects, i, j), axis=1) if len(i) else np.zeros(0, bool)
    i, j, _ = _keep_nearest(i, j, space.distance(i, j), k, later)
    return Targets(i=i, j=j, w=labels.pair_weights(i, j) if labels.weighted else None)


def _pair_shares(objects: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(len i, m) bool: whether object a of example i[t] is among example j[t]'s objects."""
    A, B = objects[i], objects[j]
    return (A[:, :, None] == B[:, None, :]).any(axis=2) & (A >= 0)


def impostor_triplets(
    Z: np.ndarray | SearchSpace,
    labels: Labels,
    targets: Targets,
    reach: np.ndarray,
    impostors: int = IMPOSTORS,
) -> tuple[np.ndarray, np.ndarray]:
    """Triplets (target p, impostor l) with d(i, l) < reach[p], l among i's nearest impostors.

    ``reach[p]`` is d(i, j) + margin (+ slack) of target p = (i, j) in the space of ``Z``
    (points or a `SearchSpace`); for each anchor i only its ``impostors`` nearest
    dissimilar examples are candidates.

    Returns
    -------
    p, imp : int arrays; the triplet is (targets.i[p], targets.j[p], imp[·]).
    """
    if targets.count == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    space = _space(Z)
    Z = space.points
    n = labels.n
    anchors = np.unique(targets.i)
    radius = np.zeros(n)
    np.maximum.at(radius, targets.i, reach)
    parts_i, parts_l = [], []
    groups = labels.groups
    grouped_anchors = anchors[groups[anchors] >= 0]
    reference = np.flatnonzero(groups >= 0)
    if len(grouped_anchors) and len(reference):
        ga, gr = groups[grouped_anchors], groups[reference]
        q, r, _ = nearest_pairs(
            Z[grouped_anchors],
            Z[reference],
            space.oversample * impostors + _overrides(labels, 1, same_group=False),
            radius=space.bound * radius[grouped_anchors],
            forbid=lambda start, stop: ga[start:stop, None] == gr[None, :],
        )
        parts_i.append(grouped_anchors[q])
        parts_l.append(reference[r])
    ni, nl = labels.partners(0)
    is_anchor = np.zeros(n, dtype=bool)
    is_anchor[anchors] = True
    sel = is_anchor[ni]
    parts_i.append(ni[sel])
    parts_l.append(nl[sel])
    i, imp = np.concatenate(parts_i), np.concatenate(parts_l)
    dissimilar = labels.lookup(i, imp) == 0
    i, imp = i[dissimilar], imp[dissimilar]
    d = space.distance(i, imp)
    inside = d < radius[i]
    i, imp, d = _keep_nearest(i[inside], imp[inside], d[inside], impostors)
    # join every target p of anchor i with every candidate of i within reach[p]
    start = np.searchsorted(i, np.arange(n))
    count = np.searchsorted(i, np.arange(n), side="right") - start
    per_target = count[targets.i]
    p = np.repeat(np.arange(targets.count), per_target)
    offset = np.arange(len(p)) - np.repeat(np.cumsum(per_target) - per_target, per_target)
    c = start[targets.i][p] + offset
    keep = d[c] < reach[p]
    return p[keep], imp[c[keep]]


def triplet_weights(
    labels: Labels, targets: Targets, p: np.ndarray, imp: np.ndarray
) -> np.ndarray | None:
    """Each triplet's weight: target pair's times impostor pair's (None when unweighted)."""
    if not labels.weighted:
        return None
    target_w = np.ones(targets.count) if targets.w is None else targets.w
    return target_w[p] * labels.pair_weights(targets.i[p], imp)


@numba.njit(cache=True)
def _pair_sq(Z: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover
    out = np.empty(len(a))
    for u in range(len(a)):
        total = 0.0
        for f in range(Z.shape[1]):
            t = Z[a[u], f] - Z[b[u], f]
            total += t * t
        out[u] = total
    return out


@numba.njit(cache=True)
def _pair_sq_gradient(
    Z: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray
) -> np.ndarray:  # pragma: no cover
    """∂/∂Z of Σ_u w_u |z_a[u] − z_b[u]|²."""
    grad = np.zeros_like(Z)
    for u in range(len(a)):
        wu = 2.0 * w[u]
        if wu == 0.0:
            continue
        for f in range(Z.shape[1]):
            t = wu * (Z[a[u], f] - Z[b[u], f])
            grad[a[u], f] += t
            grad[b[u], f] -= t
    return grad


class TripletSet:
    """A fixed set of candidate triplets, evaluated many times by an optimiser.

    Every pair the loss touches is listed once (``a``, ``b``); a metric gives the distance
    of each pair and gets back each pair's coefficient in the loss.  ``weights``: each
    triplet's weight (`triplet_weights`), the pulls weighted by ``targets.w``; None (and
    targets without weights): the unweighted loss.
    """

    def __init__(
        self,
        targets: Targets,
        p: np.ndarray,
        imp: np.ndarray,
        n: int,
        weights: np.ndarray | None = None,
    ) -> None:
        self.targets = targets
        self.n = n
        self.p = p
        self.imp = imp
        self.triplet_w = weights
        target_key = targets.i * n + targets.j
        impostor_key = targets.i[p] * n + imp
        self.keys = np.unique(np.concatenate([target_key, impostor_key]))
        self.a, self.b = self.keys // n, self.keys % n
        self.target_pos = np.searchsorted(self.keys, target_key)
        self.impostor_pos = np.searchsorted(self.keys, impostor_key)

    def __len__(self) -> int:
        return len(self.p)

    def contains(self, p: np.ndarray, imp: np.ndarray) -> bool:
        """Whether every triplet (p, imp) is in this set."""
        mine = np.unique(self.p * self.n + self.imp)
        return bool(np.all(np.isin(p * self.n + imp, mine, assume_unique=False)))

    def weights(
        self, d_pairs: np.ndarray, margin: float, push_weight: float
    ) -> tuple[float, np.ndarray, int]:
        """Loss and the coefficient of every pair, given the distance of every pair.

        Returns
        -------
        loss, pair_weight, active
            The loss equals Σ pair_weight · d_pairs + constant at the current hinges.
        """
        d_target = d_pairs[self.target_pos]
        hinge = margin + d_target[self.p] - d_pairs[self.impostor_pos]
        on = hinge > 0
        m = len(self.keys)
        if self.triplet_w is None and self.targets.w is None:
            per_target = np.bincount(self.p[on], minlength=self.targets.count)
            loss = float(d_target.sum() + push_weight * hinge[on].sum())
            w = np.bincount(self.target_pos, weights=1.0 + push_weight * per_target, minlength=m)
            w -= push_weight * np.bincount(self.impostor_pos[on], minlength=m)
            return loss, w, int(on.sum())
        pull = np.ones(self.targets.count) if self.targets.w is None else self.targets.w
        tw = np.ones(len(self.p)) if self.triplet_w is None else self.triplet_w
        per_target = np.bincount(self.p[on], weights=tw[on], minlength=self.targets.count)
        # products then sums, so that weights of 1 give the unweighted loss bit for bit
        loss = float((pull * d_target).sum() + push_weight * (tw[on] * hinge[on]).sum())
        w = np.bincount(self.target_pos, weights=pull + push_weight * per_target, minlength=m)
        w -= push_weight * np.bincount(self.impostor_pos[on], weights=tw[on], minlength=m)
        return loss, w, int(on.sum())

    def weights_distances(self, Z: np.ndarray) -> np.ndarray:
        """|z_a − z_b|² of every pair."""
        return _pair_sq(np.ascontiguousarray(Z), self.a, self.b)

    def euclidean(
        self, Z: np.ndarray, margin: float, push_weight: float
    ) -> tuple[float, np.ndarray]:
        """Loss with d = |z_a − z_b|², and its gradient with respect to Z."""
        Z = np.ascontiguousarray(Z)
        loss, w, _ = self.weights(_pair_sq(Z, self.a, self.b), margin, push_weight)
        return loss, _pair_sq_gradient(Z, self.a, self.b, w)


def typical_target_distance(Z: np.ndarray, targets: Targets) -> float:
    """Median squared distance of the target pairs (1 if there are none or it is 0)."""
    if targets.count == 0:
        return 1.0
    value = float(np.median(_pair_d2(Z, targets.i, targets.j)))
    return value if value > 0 else 1.0


def target_distances(Z: np.ndarray, targets: Targets) -> np.ndarray:
    """Squared distances of the target pairs in the space of ``Z``."""
    return _pair_d2(Z, targets.i, targets.j)
