"""The interactive study (paper §7.F, Table II) as a UI-free state machine.

After the queries of a teaching session, the placement of two new objects is computed under
each chosen metric (default: the paper's eight) for the session's demos.  The teacher is
shown them one by one in a random order, blind — a `BlindPlacement` carries no metric name —
and scores each good (1) / half (0.5) / wrong (0), optionally saying whether a person could
have made it.  Every score is committed as it is given (a study interrupted resumes where it
stopped); `study_report` averages the scores per metric over all saved studies.

Each metric is a prior of its kind: the database's own prior when it is of that kind,
baselines as they are, other learned kinds fitted once on the database D and stored (note
``study metric``) so that later studies reuse them.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from teachbot.errors import InputError
from teachbot.geometry import Pose
from teachbot.placements import SCORES, placement_scene
from teachbot.scene import Scene
from teachbot.store import Store
from teachbot.store.schema import now

#: The eight metrics of the paper's Table II.
PAPER_METHODS = (
    "euclidean",
    "bhattacharyya",
    "kl",
    "js",
    "chi2",
    "chi2-lmnn",
    "lmnn",
    "gb-lmnn",
)
#: The paper's Table II: mean human score per metric.
PAPER_TABLE_II = {
    "euclidean": 0.49,
    "bhattacharyya": 0.54,
    "kl": 0.56,
    "js": 0.56,
    "chi2": 0.60,
    "chi2-lmnn": 0.63,
    "lmnn": 0.72,
    "gb-lmnn": 0.71,
}
STUDY_NOTE = "study metric"


def score_statistics(scores: Sequence[float]) -> dict[str, Any]:
    """``mean``, ``sem`` (standard error, ddof 1; 0 for one score) and ``n`` of scores."""
    scores = np.asarray(scores, dtype=float)
    n = len(scores)
    if n == 0:
        return {"mean": None, "sem": None, "n": 0}
    sem = float(np.std(scores, ddof=1) / np.sqrt(n)) if n > 1 else 0.0
    return {"mean": round(float(scores.mean()), 4), "sem": round(sem, 4), "n": n}


@dataclass(frozen=True)
class BlindPlacement:
    """What the teacher sees of one placement: no metric name.

    Attributes
    ----------
    position : 0-based place in the study's random order.
    total : placements in the study.
    scene : the placement as a scene (reference upright at the origin), or ``None`` when the
        metric found no feasible pose (it is then scored wrong without asking).
    score, human : the teacher's answers so far (``None``: not given).
    """

    position: int
    total: int
    scene: Scene | None
    score: float | None
    human: bool | None


def study_metric(store: Store, kind: str, preset: str, seed: int = 0) -> tuple[int, Any]:
    """(id, metric) of kind ``kind`` for a study: the prior if of that kind, else a stored
    study metric of that kind, else one fitted on D now and stored."""
    from teachbot.metrics import make_metric
    from teachbot.store.building import fit_prior

    prior_id = store.prior_metric_id()
    if store.metric_info(prior_id).kind == kind:
        return prior_id, store.metric(prior_id)
    rows = store.query(
        "SELECT id FROM metrics WHERE kind = ? AND note = ? AND preset = ? ORDER BY id DESC"
        " LIMIT 1",
        (kind, STUDY_NOTE, preset),
    )
    if rows:
        return rows[0][0], store.metric(rows[0][0])
    metric = make_metric(kind)
    if getattr(metric, "_needs_fit", True):
        ids = store.scene_ids(in_database=True)
        metric = fit_prior(store.descriptors(ids, preset), store.similarity(ids), kind, seed)
    return store.add_metric(metric, preset=preset, note=STUDY_NOTE), metric


def plan_placements(
    store: Store,
    session_id: int,
    reference_spec: str,
    object_spec: str,
    methods: Sequence[str],
    *,
    seed: int = 0,
    search_options: Any = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, tuple[Pose, float] | None]:
    """The best pose (and loss) under each metric for the session's demos; ``None``: none."""
    from teachbot.geometry import load_model
    from teachbot.imitation import SearchOptions, search_pose
    from teachbot.teaching import TeachingSession

    session = TeachingSession.resume(store, session_id)
    reference, obj = load_model(reference_spec), load_model(object_spec)
    # `teachbot teach`'s placement unless told otherwise; the session's descriptor, one pose
    options = (search_options or SearchOptions.placement()).replace(
        preset=session.preset, leaf=session.leaf, seed=seed, top=1
    )
    tilts = session.demo_tilts() if options.match_tilt else None
    demos = session.demo_descriptors()
    placements: dict[str, tuple[Pose, float] | None] = {}
    for number, method in enumerate(methods, 1):
        if progress is not None:
            progress(f"placing {number} of {len(methods)}")  # no metric name: the study is blind
        _, metric = study_metric(store, method, session.preset, seed)
        result = search_pose(demos, metric, reference, obj, options, demo_tilts=tilts)
        best = result.best
        placements[method] = None if best is None else (best.pose, float(best.loss))
    return placements


class Study:
    """One study stored in a `Store`; see the module docstring."""

    def __init__(self, store: Store, study_id: int) -> None:
        self.store = store
        self.id = int(study_id)
        rows = store.query(
            "SELECT session_id, reference_model, object_model, ended FROM studies WHERE id = ?",
            (self.id,),
        )
        if not rows:
            raise InputError(f"no study with id {study_id}")
        self.session_id, self.reference_model, self.object_model, _ = rows[0]

    @classmethod
    def create(
        cls,
        store: Store,
        session_id: int,
        reference_spec: str,
        object_spec: str,
        placements: dict[str, tuple[Pose, float] | None],
        *,
        teacher: str,
        seed: int | None = None,
    ) -> Study:
        """Store a study of ``placements`` (metric kind → pose and loss) in a random order.

        ``seed`` fixes the order (default: a fresh random one, stored with the study).
        """
        session = store.session_row(session_id)
        if session["status"] == "asking":
            raise InputError(f"session {session_id} is still asking: answer its queries first")
        if not placements:
            raise InputError("a study needs at least one metric")
        teacher = (teacher or "").strip()
        if not teacher:
            raise InputError("a study needs the teacher's name")
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31))
        methods = list(placements)
        order = [methods[i] for i in np.random.default_rng(seed).permutation(len(methods))]
        with store.transaction() as db:
            study_id = db.execute(
                "INSERT INTO studies(session_id, teacher, reference_model, object_model, seed,"
                " started) VALUES (?, ?, ?, ?, ?, ?)",
                (session_id, teacher, reference_spec, object_spec, seed, now()),
            ).lastrowid
            for position, method in enumerate(order):
                placed = placements[method]
                db.execute(
                    "INSERT INTO study_placements(study_id, position, method, pose, loss, score)"
                    " VALUES (?, ?, ?, ?, ?, ?)",
                    (
                        study_id,
                        position,
                        method,
                        None if placed is None else json.dumps(placed[0].to_json()),
                        None if placed is None else placed[1],
                        0.0 if placed is None else None,  # nothing placed: wrong
                    ),
                )
        return cls(store, study_id)

    # ------------------------------------------------------------------ reading

    def _rows(self) -> list[tuple]:
        return self.store.query(
            "SELECT position, pose, score, human FROM study_placements WHERE study_id = ?"
            " ORDER BY position",
            (self.id,),
        )

    def placements(self) -> list[BlindPlacement]:
        """Every placement in the order shown, blind."""
        rows = self._rows()
        out = []
        for position, pose, score, human in rows:
            scene = None
            if pose is not None:
                data = json.loads(pose)
                scene = placement_scene(
                    self.reference_model,
                    self.object_model,
                    Pose(np.asarray(data["translation"]), np.asarray(data["rotation"])),
                    name=f"placement {position + 1}",
                )
            out.append(
                BlindPlacement(
                    position, len(rows), scene, score, None if human is None else bool(human)
                )
            )
        return out

    @property
    def current(self) -> BlindPlacement | None:
        """The first placement not yet scored."""
        return next((p for p in self.placements() if p.score is None), None)

    @property
    def finished(self) -> bool:
        return self.current is None

    # ------------------------------------------------------------------ scoring

    def score(self, value: float, human: bool | None = None, position: int | None = None) -> None:
        """Score the current placement (or ``position``): 0, 0.5 or 1, and optionally
        whether a person could have made it.  Committed before returning."""
        if isinstance(value, bool) or value not in SCORES:
            raise InputError(f"a score is 0, 0.5 or 1, got {value!r}")
        if human is not None and not isinstance(human, bool):
            raise InputError(f"'could a person have made this?' is yes or no, got {human!r}")
        if position is None:
            current = self.current
            if current is None:
                raise InputError(f"study {self.id} is finished")
            position = current.position
        with self.store.transaction() as db:
            changed = db.execute(
                "UPDATE study_placements SET score = ?, human = ?, scored_at = ?"
                " WHERE study_id = ? AND position = ? AND pose IS NOT NULL",
                (float(value), None if human is None else int(human), now(), self.id, position),
            ).rowcount
            if not changed:
                raise InputError(f"study {self.id} has no placement {position} to score")
            remaining = db.execute(
                "SELECT COUNT(*) FROM study_placements WHERE study_id = ? AND score IS NULL",
                (self.id,),
            ).fetchone()[0]
            if not remaining:
                db.execute("UPDATE studies SET ended = ? WHERE id = ?", (now(), self.id))

    def reveal(self) -> list[dict[str, Any]]:
        """The metric behind each placement, in the order shown — only once all are scored."""
        if not self.finished:
            raise InputError(f"study {self.id} is not finished: its metrics stay hidden")
        return [
            {"position": p, "method": m, "score": s, "human": None if h is None else bool(h)}
            for p, m, s, h in self.store.query(
                "SELECT position, method, score, human FROM study_placements"
                " WHERE study_id = ? ORDER BY position",
                (self.id,),
            )
        ]


def study_report(store: Store) -> dict[str, Any]:
    """Per metric over every saved study: mean score, standard error, count (Table II), and
    the share of placements judged made by a person where that was answered."""
    from teachbot.metrics import DISPLAY_NAMES

    rows = store.query(
        "SELECT method, score, human FROM study_placements WHERE score IS NOT NULL"
        " ORDER BY study_id, position"
    )
    methods = list(dict.fromkeys(method for method, _, _ in rows))
    table = []
    for method in sorted(methods, key=lambda m: PAPER_TABLE_II.get(m, 9.0)):
        scores = [s for m, s, _ in rows if m == method]
        human = [h for m, _, h in rows if m == method and h is not None]
        table.append(
            {
                "name": DISPLAY_NAMES.get(method, method),
                "kind": method,
                **score_statistics(scores),
                "human": round(float(np.mean(human)), 4) if human else None,
                "paper": PAPER_TABLE_II.get(method),
            }
        )
    answered = [h for _, _, h in rows if h is not None]
    studies = store.query("SELECT COUNT(*) FROM studies WHERE ended IS NOT NULL")[0][0]
    return {
        "judge": "people",
        "studies": studies,
        "methods": table,
        "human": round(float(np.mean(answered)), 4) if answered else None,
    }
