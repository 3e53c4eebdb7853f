"""The teaching session (paper §6.1, DESIGN.md §6) as a UI-free state machine.

States: ``asking`` → ``decided`` → ``placed`` → ``scored`` → ``finished``.

* ``start``: the demos D′ are described; for each demo the Q = 8 nearest scenes of the
  database D under the prior metric are retrieved; D_NN, their union, is asked once per
  scene, round-robin by rank over the demos (every demo's nearest neighbour first, then every
  demo's second, …), so the most telling questions come first.
* The teacher answers yes / no per neighbour, may skip one (a skipped query does not count in
  ε_NN and its scene stays out of D*), change an earlier answer, or undo the last action.
  A neighbour's answer says whether that scene shows the *new relation*, so it applies to
  every demo: answering neighbour j labels (d, j) for every demo d.  Each answer is committed
  (with its labels) in its own transaction as it is given.
* ``decide``: ε_NN = yes / answered; ε_NN ≥ 0.77 (compared exactly on integers) keeps the
  prior metric, otherwise a local metric of the prior's kind is learned on D* = D′ ∪ D_NN
  with the full Y* of `local_similarity` (no/no → 1 is used here only), starting from the
  prior and pulled towards it (`teachbot.metrics.local`).
* ``imitate`` runs the pose search with the chosen metric; ``score`` records 0 / 0.5 / 1,
  and the scored placement becomes a scene labelled against the demos (`teachbot.placements`:
  good → 1, wrong → 0, half → none); placing again after a good or wrong score searches with
  a local metric re-learned on D* plus the scored placements (`placement_metric`).
* ``finish``: the demos join D and Y grows by demo–demo 1, the teacher's answers and the
  valid implications of `implied_labels` (yes/yes → 1, yes/no → 0, never no/no → 1).
  The answers' labels are stored as the answers are given, but they only count in Y from
  the finish on: Y is read over D (`Store.scene_ids`), which the demos join at the finish.

Nothing is kept only in memory: a session object is a view of its rows in the store, so a
session interrupted at any point resumes (`TeachingSession.resume`) exactly where it stopped.
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF, ObjectModel
from teachbot.scene import Scene
from teachbot.store import Store
from teachbot.store.schema import now
from teachbot.teaching_delete import Deleted, delete_session
from teachbot.teaching_demos import (
    content_hash,
    demo_relations,
    describe_demos,
    distinct_demos,
    identical_scene_ids,
    nearest_queries,
    reusable_scenes,
    reused_scenes,
)
from teachbot.teaching_records import (
    ANSWERS_FROM_DB,
    SKIPPED,
    Decision,
    Query,
    Summary,
    answer_to_db,
)
from teachbot.teaching_rules import (
    EPS_STAR_PERCENT,
    NEIGHBOURS,
    SCORES,
    implied_labels,
    keeps_prior,
    local_similarity,
    round_robin,
)
from teachbot.teaching_view import SessionView

__all__ = [
    "EPS_STAR_PERCENT",
    "NEIGHBOURS",
    "SCORES",
    "SKIPPED",
    "Decision",
    "Deleted",
    "Query",
    "SessionView",
    "Summary",
    "TeachingSession",
    "content_hash",
    "delete_session",
    "demo_relations",
    "identical_scene_ids",
    "implied_labels",
    "keeps_prior",
    "local_similarity",
    "reusable_scenes",
    "round_robin",
]


def _fit_local_metric(prior: Any, X: np.ndarray, Y: Any) -> Any:
    """`teachbot.metrics.local.fit_local_metric`; a module-level hook so tests can stand in."""
    from teachbot.metrics.local import fit_local_metric

    return fit_local_metric(prior, X, Y)


def _checked_names(
    relation: str, teacher: str, demos: Sequence[Scene], neighbours: int
) -> tuple[str, str]:
    """(relation, teacher) stripped, once the arguments of `TeachingSession.start` are valid."""
    relation = (relation or "").strip()
    teacher = (teacher or "").strip()
    if not relation:
        raise InputError("a session needs the new relation's name")
    if not teacher:
        raise InputError("a session needs the teacher's name")
    if len(demos) < 1:
        raise InputError("a session needs at least one demonstration")
    if not isinstance(neighbours, int) or neighbours < 1:
        raise InputError(f"neighbours per demo must be a positive integer, got {neighbours!r}")
    return relation, teacher


# --------------------------------------------------------------------------- the session


class TeachingSession(SessionView):
    """A teaching session stored in a `Store`; see the module docstring for the rules.

    Reading it (state, queries, counts, decision) is `teachbot.teaching_view.SessionView`'s.
    """

    # ------------------------------------------------------------------ creating

    @classmethod
    def start(
        cls,
        store: Store,
        relation: str,
        teacher: str,
        demos: Sequence[Scene],
        neighbours: int = NEIGHBOURS,
        *,
        descriptors: np.ndarray | None = None,
        leaf: float = DEFAULT_LEAF,
    ) -> TeachingSession:
        """Start a session: store the demos and the queries of their nearest neighbours.

        Parameters
        ----------
        store : the database; its prior metric retrieves the neighbours from D.
        relation : name of the new relation.
        teacher : who is teaching.
        demos : the demonstrations D′ (at least one).
        neighbours : Q, neighbours per demo.
        descriptors : (len(demos), K), optional
            The demos' descriptors under the prior's preset, if already computed.
        leaf : voxel size of the descriptors.

        Identical demos count once; stored scenes identical to a demo are never asked about,
        and those of the relation in D are reused as the demo (`teachbot.teaching_demos`).
        """
        relation, teacher = _checked_names(relation, teacher, demos, neighbours)
        prior_id = store.prior_metric_id()
        preset = store.metric_info(prior_id).preset
        demos, hashes, demo_X = distinct_demos(
            demos, describe_demos(demos, descriptors, preset, leaf)
        )
        in_database = store.scene_ids(in_database=True)
        same, reuse = reused_scenes(store, relation, hashes, demo_X, in_database, preset, leaf)
        order = nearest_queries(
            store, prior_id, demo_X, in_database, neighbours, preset, leaf, exclude=same
        )
        with store.transaction() as db:
            session_id = db.execute(
                "INSERT INTO sessions(uid, relation, teacher, status, started, neighbours, preset,"
                " leaf, prior_metric_id) VALUES (?, ?, ?, 'asking', ?, ?, ?, ?, ?)",
                (uuid.uuid4().hex, relation, teacher, now(), neighbours, preset, leaf, prior_id),
            ).lastrowid
            demo_ids = [
                reuse[h]
                if h in reuse
                else store.add_scene(
                    scene, relation=relation, source="session", session_id=session_id
                )
                for scene, h in zip(demos, hashes, strict=True)
            ]
            new = [i for i, h in enumerate(hashes) if h not in reuse]
            store.put_descriptors([demo_ids[i] for i in new], demo_X[new], preset, leaf)
            db.execute(
                "UPDATE sessions SET demos = ? WHERE id = ?", (json.dumps(demo_ids), session_id)
            )
            db.executemany(
                "INSERT INTO queries(session_id, position, demo_index, scene_id, rank, distance)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                [(session_id, position, *item) for position, item in enumerate(order)],
            )
        return cls(store, session_id)

    @classmethod
    def resume(cls, store: Store, session_id: int) -> TeachingSession:
        """The stored session, in the state it was left in."""
        return cls(store, session_id)

    # ------------------------------------------------------------------ answering

    def _require(self, *states: str) -> None:
        self._reload()
        if self.state not in states:
            if self.state == "finished":
                raise InputError(f"session {self.id} is finished")
            raise InputError(
                f"session {self.id} is {self.state}; this needs it {' or '.join(states)}"
            )

    def _reopen_if_decided(self, db) -> None:
        """A changed answer after the decision invalidates it: back to asking."""
        if self.state == "decided":
            db.execute(
                "UPDATE sessions SET status = 'asking', decision = NULL, eps_nn = NULL,"
                " local_metric_id = NULL WHERE id = ?",
                (self.id,),
            )

    def _query(self, index: int | None) -> Query:
        if index is None:
            query = self.current
            if query is None:
                raise InputError("every query is answered or skipped")
            return query
        if not isinstance(index, int) or not 0 <= index < len(self._queries):
            raise InputError(f"no query {index!r} (the session has {len(self._queries)})")
        return self._queries[index]

    def _write_labels(self, scene_id: int, answer: Any) -> None:
        """The teacher labels (demo, neighbour) for every demo, or withdraw them."""
        pairs = [(demo, scene_id) for demo in self.demo_ids]
        if answer is True or answer is False:
            self.store.add_labels([(d, j, int(answer)) for d, j in pairs], "teacher", self.id)
        else:
            self.store.remove_labels(pairs, "teacher", self.id)

    def _set_answer(self, query: Query, answer: Any) -> Query:
        with self.store.transaction() as db:
            self._reopen_if_decided(db)
            stored = db.execute(
                "SELECT answer FROM queries WHERE session_id = ? AND position = ?",
                (self.id, query.index),
            ).fetchone()[0]
            stamp = now()
            db.execute(
                "UPDATE queries SET answer = ?, answered_at = ?"
                " WHERE session_id = ? AND position = ?",
                (answer_to_db(answer), stamp, self.id, query.index),
            )
            db.execute(
                "INSERT INTO answer_log(session_id, position, previous, answer, at)"
                " VALUES (?, ?, ?, ?, ?)",
                (self.id, query.index, stored, answer_to_db(answer), stamp),
            )
            self._write_labels(query.scene_id, answer)
        self._reload()
        return self._queries[query.index]

    def answer(self, yes: bool, index: int | None = None) -> Query:
        """Answer the current query (or change the answer of query ``index``).

        Returns the query with its new answer.  Committed before returning.
        """
        self._require("asking", "decided")
        if not isinstance(yes, bool | np.bool_):
            raise InputError(f"an answer is yes (True) or no (False), got {yes!r}")
        return self._set_answer(self._query(index), bool(yes))

    def skip(self, index: int | None = None) -> Query:
        """Skip the current query (or query ``index``): it does not count in ε_NN."""
        self._require("asking", "decided")
        return self._set_answer(self._query(index), SKIPPED)

    def undo(self) -> Query | None:
        """Undo the last answer, skip or change.

        Returns the restored query, or ``None`` when there is nothing to undo.
        """
        self._require("asking", "decided")
        with self.store.transaction() as db:
            row = db.execute(
                "SELECT id, position, previous FROM answer_log WHERE session_id = ?"
                " ORDER BY id DESC LIMIT 1",
                (self.id,),
            ).fetchone()
            if row is None:
                return None
            log_id, position, previous = row
            self._reopen_if_decided(db)
            answered_at = None
            if previous is not None:
                before = db.execute(
                    "SELECT at FROM answer_log WHERE session_id = ? AND position = ? AND id < ?"
                    " ORDER BY id DESC LIMIT 1",
                    (self.id, position, log_id),
                ).fetchone()
                answered_at = before[0] if before else None
            db.execute(
                "UPDATE queries SET answer = ?, answered_at = ?"
                " WHERE session_id = ? AND position = ?",
                (previous, answered_at, self.id, position),
            )
            db.execute("DELETE FROM answer_log WHERE id = ?", (log_id,))
            self._write_labels(self._queries[position].scene_id, ANSWERS_FROM_DB[previous])
        self._reload()
        return self._queries[position]

    # ------------------------------------------------------------------ deciding

    def local_problem(self) -> tuple[list[int], np.ndarray, np.ndarray]:
        """D* (scene ids: demos, answered neighbours in asking order, then the placements
        scored good or wrong, `teachbot.placements`), X*, Y*.

        A placement scored good counts as a neighbour answered yes, wrong as one answered no.
        """
        from teachbot.placements import placement_answers

        answered = [
            (q.scene_id, q.answer) for q in self._queries if q.answer is True or q.answer is False
        ]
        answered += placement_answers(self.store, self.id)
        ids = self.demo_ids + [scene_id for scene_id, _ in answered]
        X = self.store.descriptors(ids, self.preset, self.leaf)
        Y = local_similarity(len(self.demo_ids), [answer for _, answer in answered])
        return ids, X, Y

    def decide(self, progress: Callable[[str], None] | None = None) -> Decision:
        """Keep the prior (ε_NN ≥ 0.77) or learn a local metric on D*; committed.

        Every query must be answered or skipped, and at least one answered.
        """
        self._reload()
        if self.state != "asking":
            if self.decision is None:
                raise InputError(f"session {self.id} is {self.state}")
            return self.decision
        counts = self.counts
        if counts["unanswered"]:
            raise InputError(
                f"{counts['unanswered']} queries are still unanswered (answer or skip them)"
            )
        yes, answered = counts["yes"], counts["yes"] + counts["no"]
        use_prior = keeps_prior(yes, answered)
        eps_nn = yes / answered
        local_id = None
        if not use_prior:
            if progress is not None:
                progress(f"ε_NN = {eps_nn:.0%} < {EPS_STAR_PERCENT}%: learning a local metric")
            local_id = self._learn_local_metric()
        with self.store.transaction() as db:
            db.execute(
                "UPDATE sessions SET status = 'decided', eps_nn = ?, decision = ?,"
                " local_metric_id = ? WHERE id = ? AND status = 'asking'",
                (eps_nn, "prior" if use_prior else "local", local_id, self.id),
            )
        self._reload()
        return self.decision

    def _learn_local_metric(self, placements: int = 0) -> int:
        prior = self._metric(self._row["prior_metric_id"])
        _, X, Y = self.local_problem()
        if placements:  # they come last in D*, and weigh as much as in a retrain
            from teachbot.placements import weigh_last

            Y = weigh_last(Y, placements)
        local = _fit_local_metric(prior, X, Y)
        note = f"local metric of session {self.id}"
        if placements:
            note += f" with {placements} scored placements"
        return self.store.add_metric(
            local,
            preset=self.preset,
            note=note,
            training={"session": self.id, "placements": placements} if placements else None,
        )

    def placement_metric(self) -> tuple[int, Any]:
        """(id, metric) the next placement is searched with.

        The decided metric until a placement is scored good or wrong; after that, a local
        metric learned on D* with the scored placements (`local_problem`), learned once per
        number of scored placements and stored.  Baselines have nothing to learn and stay.
        """
        from teachbot.placements import placement_answers

        decision = self.decision
        placements = len(placement_answers(self.store, self.id))
        if not placements or not getattr(decision.metric, "_needs_fit", True):
            return decision.metric_id, decision.metric
        training = json.dumps({"session": self.id, "placements": placements})
        rows = self.store.query(
            "SELECT id FROM metrics WHERE training = ? ORDER BY id DESC LIMIT 1", (training,)
        )
        metric_id = rows[0][0] if rows else self._learn_local_metric(placements)
        return metric_id, self._metric(metric_id)

    # ------------------------------------------------------------------ imitating

    def imitate(
        self,
        reference_model: ObjectModel,
        object_model: ObjectModel,
        options=None,
        progress=None,
        cancel=None,
        stage=None,
    ):
        """Search the object's pose with the decided metric (`teachbot.imitation.search_pose`).

        ``options``: a `teachbot.imitation.SearchOptions` (default: the paper's search); its
        preset and leaf are the session's, and with ``match_tilt`` the demos' tilts are
        matched (with ``match_contact`` what they touched); ``stage`` is `search_pose`'s.
        The best candidate is stored as the session's result (state ``placed``) with the
        options it was searched with, replacing an earlier search's result that was not
        scored (searching again supersedes it); a cancelled search that found nothing
        stores nothing.
        """
        self._require("decided", "placed", "scored")
        try:
            from teachbot.imitation import SearchOptions, search_pose
        except ImportError as exc:
            raise RuntimeError(
                f"the pose search (teachbot.imitation) is not available: {exc}"
            ) from None
        metric_id, metric = self.placement_metric()
        options = (options or SearchOptions()).replace(preset=self.preset, leaf=self.leaf)
        result = search_pose(
            self.demo_descriptors(),
            metric,
            reference_model,
            object_model,
            options,
            demo_tilts=self.demo_tilts() if options.match_tilt else None,
            demo_contacts=self.demo_contacts() if options.match_contact else None,
            progress=progress,
            cancel=cancel,
            stage=stage,
        )
        if result.poses:
            best = result.poses[0]
            self.record_placement(
                reference_model.name,
                object_model.name,
                best.pose,
                best.loss,
                best.collision_free,
                metric_id,
                search_options=result.options.to_json(),
            )
        return result

    def record_placement(
        self,
        reference_spec: str,
        object_spec: str,
        pose: Any,
        loss: float,
        collision_free: bool | None,
        metric_id: int | None,
        search_options: dict[str, Any] | None = None,
    ) -> int:
        """Store a placement of the object relative to the upright reference (state ``placed``).

        `imitate` stores its best pose with this; an experiment that ranks poses of its own
        (``teachbot eval generalize --feedback``) stores its best one.  ``search_options``:
        how it was searched (`SearchOptions.to_json`), shown by review.  Returns the result id.
        """
        self._require("decided", "placed", "scored")
        with self.store.transaction() as db:
            # searching again supersedes an earlier result that was not scored
            db.execute("DELETE FROM results WHERE session_id = ? AND score IS NULL", (self.id,))
            result_id = db.execute(
                "INSERT INTO results(session_id, metric_id, reference_model, object_model,"
                " pose, loss, collision_free, created, search_options)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    self.id,
                    metric_id,
                    reference_spec,
                    object_spec,
                    json.dumps(pose.to_json()),
                    float(loss),
                    None if collision_free is None else int(bool(collision_free)),
                    now(),
                    None if search_options is None else json.dumps(search_options),
                ),
            ).lastrowid
            db.execute("UPDATE sessions SET status = 'placed' WHERE id = ?", (self.id,))
        self._reload()
        return result_id

    def show_result(self, candidate: Any) -> None:
        """The teacher is looking at ``candidate`` (another pose of the latest search).

        The session's unscored result becomes that pose, so that the score (and a resume)
        is about the pose the teacher saw.
        """
        self._require("placed")
        with self.store.transaction() as db:
            db.execute(
                "UPDATE results SET pose = ?, loss = ?, collision_free = ?"
                " WHERE id = (SELECT MAX(id) FROM results WHERE session_id = ?)"
                " AND score IS NULL",
                (
                    json.dumps(candidate.pose.to_json()),
                    float(candidate.loss),
                    int(bool(candidate.collision_free)),
                    self.id,
                ),
            )

    def score(self, value: float) -> None:
        """The teacher's score of the latest result: 0, 0.5 or 1.

        The placement becomes a scene with labels to the demos (`teachbot.placements`:
        good y = 1, wrong y = 0, half none), in the same transaction as the score.
        """
        from teachbot.placements import record_scored_placement

        self._require("placed", "scored")
        if isinstance(value, bool) or value not in SCORES:
            raise InputError(f"a score is 0, 0.5 or 1, got {value!r}")
        with self.store.transaction() as db:
            result_id = db.execute(
                "SELECT MAX(id) FROM results WHERE session_id = ?", (self.id,)
            ).fetchone()[0]
            db.execute("UPDATE results SET score = ? WHERE id = ?", (float(value), result_id))
            record_scored_placement(
                self.store,
                self.id,
                result_id,
                float(value),
                self.demo_ids,
                self.relation,
                self.preset,
                self.leaf,
            )
            db.execute("UPDATE sessions SET status = 'scored' WHERE id = ?", (self.id,))
        self._reload()

    # ------------------------------------------------------------------ saving

    def finish(self) -> Summary:
        """Save: the demos join D; Y grows by demo–demo 1, the answers and valid implications.

        A session still asking with every query answered or skipped is decided first.  It
        may finish without a placement ("finish without placing"): its demos and answers
        join the database all the same; a placement shown but not scored is dropped.
        """
        self._reload()
        if self.state == "asking":
            self.decide()
        self._require("decided", "placed", "scored")
        demos = self.demo_ids
        answers = {
            q.scene_id: q.answer for q in self._queries if q.answer is True or q.answer is False
        }
        with self.store.transaction() as db:
            self.store.add_labels(
                [(a, b, 1) for i, a in enumerate(demos) for b in demos[i + 1 :]], "teacher", self.id
            )
            self.store.add_labels(
                [(d, j, int(y)) for j, y in answers.items() for d in demos], "teacher", self.id
            )
            self.store.add_labels(implied_labels(answers), "implied", self.id)
            db.execute("DELETE FROM results WHERE session_id = ? AND score IS NULL", (self.id,))
            db.execute(
                "UPDATE sessions SET status = 'finished', ended = ? WHERE id = ?", (now(), self.id)
            )
        self._reload()
        counts = dict(
            self.store.query(
                "SELECT source, COUNT(*) FROM labels WHERE session_id = ? GROUP BY source",
                (self.id,),
            )
        )
        return Summary(
            self.id,
            self.relation,
            demos,
            self._row["eps_nn"],
            self._row["decision"],
            self.decision.metric_id if self.decision else None,
            self.score_value,
            counts,
        )
