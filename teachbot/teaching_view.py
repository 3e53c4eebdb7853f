"""A teaching session as a view of its rows in the store (DESIGN.md §6).

`SessionView` reads a stored session: its state, demos, queries with their answers, counts,
ε_NN and decision.  `teachbot.teaching.TeachingSession` adds the steps that change it; since
nothing is kept only in memory, every step ends by reloading the view (`_reload`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from teachbot.scene import Scene
from teachbot.store import Store
from teachbot.teaching_records import ANSWERS_FROM_DB, SKIPPED, Decision, Query


class SessionView:
    """The rows of stored session ``session_id``, read (and cached) from ``store``."""

    def __init__(self, store: Store, session_id: int) -> None:
        self.store = store
        self.id = int(session_id)
        self._scenes: dict[int, Scene] = {}
        self._metrics: dict[int, Any] = {}
        self._row = store.session_row(self.id)
        self._queries: list[Query] = []
        self._reload()

    def _reload(self) -> None:
        self._row = self.store.session_row(self.id)
        queries = []
        for row in self.store.queries(self.id):
            scene_id = row["scene_id"]
            if scene_id not in self._scenes:
                self._scenes[scene_id] = self.store.scene(scene_id)
            queries.append(
                Query(
                    row["position"],
                    row["demo_index"],
                    scene_id,
                    self._scenes[scene_id],
                    row["rank"],
                    row["distance"],
                    ANSWERS_FROM_DB[row["answer"]],
                )
            )
        self._queries = queries

    @property
    def state(self) -> str:
        """``asking``, ``decided``, ``placed``, ``scored`` or ``finished``."""
        return self._row["status"]

    @property
    def relation(self) -> str:
        return self._row["relation"]

    @property
    def teacher(self) -> str:
        return self._row["teacher"]

    @property
    def demo_ids(self) -> list[int]:
        return list(self._row["demos"])

    @property
    def demos(self) -> list[Scene]:
        return [self._scene(i) for i in self.demo_ids]

    @property
    def preset(self) -> str:
        return self._row["preset"]

    @property
    def leaf(self) -> float:
        return self._row["leaf"]

    @property
    def queries(self) -> list[Query]:
        return list(self._queries)

    @property
    def current(self) -> Query | None:
        """The next unanswered query in asking order (skipped ones are not unanswered)."""
        return next((q for q in self._queries if q.answer is None), None)

    @property
    def finished_asking(self) -> bool:
        return all(q.answer is not None for q in self._queries)

    @property
    def counts(self) -> dict[str, int]:
        """Queries by answer: ``yes``, ``no``, ``skipped``, ``unanswered``, ``total``."""
        answers = [q.answer for q in self._queries]
        return {
            "yes": sum(a is True for a in answers),
            "no": sum(a is False for a in answers),
            "skipped": sum(a is SKIPPED for a in answers),
            "unanswered": sum(a is None for a in answers),
            "total": len(answers),
        }

    @property
    def eps_nn(self) -> float | None:
        """ε_NN = yes / answered (skipped queries excluded); ``None`` before any answer."""
        counts = self.counts
        answered = counts["yes"] + counts["no"]
        return counts["yes"] / answered if answered else None

    @property
    def decision(self) -> Decision | None:
        if self._row["decision"] is None:
            return None
        use_prior = self._row["decision"] == "prior"
        metric_id = self._row["prior_metric_id"] if use_prior else self._row["local_metric_id"]
        return Decision(self._row["eps_nn"], use_prior, self._metric(metric_id), metric_id)

    @property
    def score_value(self) -> float | None:
        results = self.store.results(self.id)
        return results[-1]["score"] if results else None

    def _scene(self, scene_id: int) -> Scene:
        if scene_id not in self._scenes:
            self._scenes[scene_id] = self.store.scene(scene_id)
        return self._scenes[scene_id]

    def _metric(self, metric_id: int) -> Any:
        if metric_id not in self._metrics:
            self._metrics[metric_id] = self.store.metric(metric_id)
        return self._metrics[metric_id]

    def demo_descriptors(self) -> np.ndarray:
        """(D′, K) descriptors of the demos under the session's preset."""
        return self.store.descriptors(self.demo_ids, self.preset, self.leaf)

    def demo_tilts(self) -> list[float]:
        """Each demo's object tilt from upright (degrees; `Scene.object_tilt`)."""
        return [scene.object_tilt() for scene in self.store.scenes(self.demo_ids)]

    def demo_contacts(self) -> list:
        """What each demo's object touches and how far from the reference
        (`teachbot.imitation.contact.scene_contact`)."""
        from teachbot.imitation.contact import scene_contact

        return [scene_contact(scene) for scene in self.store.scenes(self.demo_ids)]
