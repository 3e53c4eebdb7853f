"""`LabelRows`: the labels y(i, j) of the `Store` (DESIGN.md §8), kept sparse.

A mixin of `teachbot.store.database.Store`, which supplies ``query`` and ``transaction``.
A pair's label is a row of the labels table per source, or shared membership of a label
group (a dataset scene's relation class, a column of the scenes table).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from teachbot.store.schema import LABEL_SOURCES

if TYPE_CHECKING:
    from teachbot.metrics.labels import Labels

# When several sources state a label for the same pair, the first of these wins.  A teacher's
# answer is direct evidence; dataset labels come from the dataset's own relation names; an
# implication (yes/yes → 1, yes/no → 0 between two neighbours of one session) is the weakest.
LABEL_PRECEDENCE = ("teacher", "dataset", "implied")


class LabelRows:
    """The label methods of `Store`: add, withdraw and read labels among scenes."""

    def add_label(self, i: int, j: int, y: int, source: str, session_id: int | None = None) -> None:
        """State y(i, j) ∈ {0, 1} from ``source``; replaces that source's earlier statement."""
        self.add_labels([(i, j, y)], source, session_id)

    def add_labels(
        self, triples: Iterable[tuple[int, int, int]], source: str, session_id: int | None = None
    ) -> None:
        """Many labels of one source at once (one transaction)."""
        if source not in LABEL_SOURCES:
            raise ValueError(f"label source must be one of {LABEL_SOURCES}, got {source!r}")
        rows = []
        for i, j, y in triples:
            if i == j:
                continue
            a, b = (int(i), int(j)) if i < j else (int(j), int(i))
            if y not in (0, 1):
                raise ValueError(f"a label is 0 or 1, got {y!r}")
            rows.append((a, b, int(y), source, session_id))
        with self.transaction() as db:
            db.executemany(
                "INSERT INTO labels(scene_a, scene_b, y, source, session_id) VALUES (?, ?, ?, ?, ?)"
                " ON CONFLICT(scene_a, scene_b, source) DO UPDATE SET y = excluded.y,"
                " session_id = excluded.session_id",
                rows,
            )

    def remove_labels(
        self, pairs: Iterable[tuple[int, int]], source: str, session_id: int | None
    ) -> None:
        """Withdraw labels a session stated (an undone answer)."""
        rows = [(min(i, j), max(i, j), source, session_id) for i, j in pairs if i != j]
        with self.transaction() as db:
            db.executemany(
                "DELETE FROM labels"
                " WHERE scene_a = ? AND scene_b = ? AND source = ? AND session_id IS ?",
                rows,
            )

    def labels(self, scene_ids: Sequence[int]) -> Labels:
        """The labels among these scenes, sparse: label groups plus explicit pairs.

        Example t of the result is ``scene_ids[t]``.  Where several sources label a pair,
        `LABEL_PRECEDENCE` decides; a label group counts as a dataset label (an implied
        label never overrides it, a teacher's answer does).  Never builds N×N.
        """
        return self.labels_and_sources(scene_ids)[0]

    def labels_and_sources(self, scene_ids: Sequence[int]) -> tuple[Labels, dict[str, int]]:
        """`labels`, and how many of its explicit pairs each source decided."""
        from teachbot.metrics.labels import Labels  # (numba, scikit-learn) only when used

        n = len(scene_ids)
        ids = np.asarray(scene_ids, dtype=np.int64)
        if n == 0:
            return Labels.create(0), {}
        top = max(self.query("SELECT COALESCE(MAX(id), 0) FROM scenes")[0][0], int(ids.max()))
        position = np.full(top + 1, -1, dtype=np.int64)
        position[ids] = np.arange(n)
        group_of = dict(
            self.query("SELECT id, label_group FROM scenes WHERE label_group IS NOT NULL")
        )
        names = sorted(set(group_of.values()))
        code = {name: c for c, name in enumerate(names)}
        groups = np.array([code[group_of[i]] if i in group_of else -1 for i in scene_ids])
        parts = []
        order = list(reversed(LABEL_PRECEDENCE))  # the strongest source comes last and wins
        for rank, source in enumerate(order):
            rows = self.query("SELECT scene_a, scene_b, y FROM labels WHERE source = ?", (source,))
            if not rows:
                continue
            a, b, y = np.array(rows, dtype=np.int64).T
            pa, pb = position[a], position[b]
            keep = (pa >= 0) & (pb >= 0)
            if source == "implied":  # weaker than the groups' dataset labels
                keep &= (groups[np.maximum(pa, 0)] < 0) | (groups[np.maximum(pb, 0)] < 0)
            parts.append(np.column_stack([pa[keep], pb[keep], y[keep], np.full(keep.sum(), rank)]))
        if not parts:
            return Labels.create(n, groups), {}
        rows = np.concatenate(parts)
        key = np.minimum(rows[:, 0], rows[:, 1]) * n + np.maximum(rows[:, 0], rows[:, 1])
        _, last = np.unique(key[::-1], return_index=True)
        rows = rows[len(key) - 1 - last]
        decided = np.bincount(rows[:, 3], minlength=len(order))
        sources = {order[r]: int(c) for r, c in enumerate(decided) if c}
        return Labels.create(n, groups, rows[:, :3]), sources

    def similarity(self, scene_ids: Sequence[int]) -> np.ndarray:
        """Y over these scenes as an N×N matrix: 1 / 0 where labelled, NaN where not.

        `labels` made dense: for small sets and tests only (50,000 scenes would be 20 GB).
        """
        return self.labels(scene_ids).to_dense()

    def label_counts(self, scene_ids: Sequence[int]) -> dict[str, Any]:
        """What labels these scenes carry: grouped scenes, groups, explicit pairs by source."""
        labels, sources = self.labels_and_sources(scene_ids)
        grouped = labels.groups >= 0
        return {
            "grouped_scenes": int(grouped.sum()),
            "groups": len(np.unique(labels.groups[grouped])),
            "pairs": labels.pair_count,
            "pairs_by_source": sources,
        }
