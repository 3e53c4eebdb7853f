"""What the teaching app needs from the database and the teaching layer, in one place.

`TeachBackend` wraps a `teachbot.store.Store` and `teachbot.teaching.TeachingSession`: the
screens ask it for plain records (`SceneSummary`, `DemoSet`, `SessionRow`) and never touch
the store themselves (the records live in `teachbot.tui.records`).
"""

from __future__ import annotations

import getpass
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from teachbot.errors import InputError
from teachbot.geometry import Pose, load_model
from teachbot.imitation import SearchOptions, options_items
from teachbot.scene import Placement, Scene
from teachbot.teaching import EPS_STAR_PERCENT, TeachingSession
from teachbot.text import plain_text
from teachbot.tui.records import (
    DemoSet,
    PartsLine,
    Placed,
    SceneSummary,
    SessionRow,
    load_scene_files,
    model_name,
    score_words,
    summarize_scene,
)

EPS_THRESHOLD = EPS_STAR_PERCENT / 100  # shown to the teacher; the rule is teaching.keeps_prior


def stored_demo_sets(store: Any, seed: int = 0) -> list[DemoSet]:
    """The built-in demo sets of the held-out relations, kept in the database.

    Read from the database (`teachbot.store.demo_sets`); made from the synthetic dataset
    and stored there the first time a database has none (slow: call it from a worker).
    ``seed``: the dataset seed the database was built from (another seed's sets replace them).
    """
    from teachbot.store.demo_sets import builtin_demo_sets

    return [
        DemoSet(
            f"{item.relation}  ({len(item.scenes)} demos, built-in)",
            item.relation,
            list(item.scenes),
        )
        for item in builtin_demo_sets(store, seed=seed)
    ]


class TeachBackend:
    """The store and teaching calls behind the teaching app.

    Parameters
    ----------
    store : teachbot.store.Store
        The open database.
    demo_sets : callable, optional
        Returns the built-in demo sets (default: `stored_demo_sets`, kept in the database;
        the start screen calls it in a worker).
    """

    def __init__(self, store: Any, demo_sets: Callable[[], list[DemoSet]] | None = None) -> None:
        self.store = store
        # a server's masked URL stays as it is (a Path would fold its //)
        self.path = store.path if getattr(store, "is_server", False) else Path(store.path)
        self._demo_sets = demo_sets or (lambda: stored_demo_sets(store))
        self._summaries: dict[Any, SceneSummary] = {}

    # ------------------------------------------------------------------ database

    def database_path_text(self) -> str:
        return str(self.path)

    @staticmethod
    def metric_display_name(kind: str) -> str:
        """A metric kind as the paper names it (``chi2-lmnn`` → ``Chi2-LMNN``)."""
        from teachbot.metrics import DISPLAY_NAMES

        return DISPLAY_NAMES.get(kind, kind)

    def database_lines(self) -> list[str]:
        """Lines describing the database and its prior metric for the start screen."""
        scenes = len(self.store.scene_ids(in_database=True))
        relations = {r for r in self.store.scene_relations(self.store.scene_ids()) if r}
        try:
            info = self.store.metric_info(self.store.prior_metric_id())
        except InputError as exc:
            prior = f"none ({exc})"
        else:
            prior = f"{self.metric_display_name(info.kind)} (metric {info.id})"
        return [
            f"database  {self.path}",
            f"{scenes} scenes of {len(relations)} relations  ·  prior metric {prior}",
        ]

    # ------------------------------------------------------------------ demos

    def demo_sets(self) -> list[DemoSet]:
        """The built-in demo sets (slow the first time: call it from a worker)."""
        return self._demo_sets()

    def default_relation_name(self, demos: Sequence[Scene]) -> str:
        """The relation named in the demo files, else ``new relation``."""
        names = {scene.relation for scene in demos if scene.relation}
        return names.pop() if len(names) == 1 else "new relation"

    def demo_warning(self, demos: Sequence[Scene]) -> str | None:
        """A warning when the demos disagree: by their files' names, or by the prior metric."""
        from teachbot.teaching import demo_relations

        names = sorted({scene.relation for scene in demos if scene.relation})
        if len(names) > 1:
            return (
                f"These demos name {len(names)} relations ({', '.join(names)}):"
                " a session teaches one."
            )
        looks = demo_relations(self.store, demos)
        seen = sorted({look for look in looks if look})
        if len(seen) > 1:
            detail = ", ".join(f"demo {i + 1} like '{look}'" for i, look in enumerate(looks))
            return f"The demos look like different relations to the robot ({detail})."
        return None

    @staticmethod
    def default_teacher() -> str:
        try:
            return getpass.getuser()
        except Exception:  # no login name (containers): any name will do
            return "teacher"

    def load_scene_files(self, text: str) -> list[Scene]:
        return load_scene_files(text)

    def stored_summary(self, scene: Scene, scene_id: int, preset: str) -> SceneSummary:
        """The summary of a stored scene, with the descriptor the metric sees (cached)."""
        key = ("scene", scene_id, preset)
        if key not in self._summaries:
            descriptor = self.store.descriptors([scene_id], preset)[0]
            self._summaries[key] = summarize_scene(scene, descriptor, preset)
        return self._summaries[key]

    # ------------------------------------------------------------------ sessions

    def start_session(
        self, relation: str, teacher: str, demos: list[Scene], neighbours: int
    ) -> TeachingSession:
        return TeachingSession.start(self.store, relation, teacher, demos, neighbours)

    def resume_session(self, session_id: int) -> TeachingSession:
        return TeachingSession.resume(self.store, session_id)

    def finish_session(self, session: TeachingSession) -> Any:
        return session.finish()

    def _rows(self) -> list[SessionRow]:
        # The same reports as `teachbot sessions list`.
        from teachbot.store.review import session_summary

        rows = []
        for session_id in reversed(self.store.session_ids()):
            summary = session_summary(self.store, session_id)
            results = self.store.results(session_id)
            rows.append(
                SessionRow(
                    id=summary["id"],
                    relation=summary["relation"],
                    teacher=summary["teacher"],
                    status=summary["status"],
                    answered=summary["answered"],
                    queries=summary["queries"],
                    eps_nn=summary["eps_nn"],
                    decision=summary["decision"],
                    score=results[-1]["score"] if results else None,
                    started=summary["started"],
                )
            )
        return rows

    def unfinished_sessions(self) -> list[SessionRow]:
        """Sessions not finished yet, newest first."""
        return [row for row in self._rows() if row.status != "finished"]

    def past_sessions(self) -> list[SessionRow]:
        """Every session, newest first."""
        return self._rows()

    def session_lines(self, session_id: int) -> list[str]:
        """A few lines about one session (from the report of `teachbot sessions show`)."""
        from teachbot.store.review import session_report

        report = session_report(self.store, session_id)
        counts = report["counts"]
        lines = [
            f"session {session_id}: '{plain_text(report['relation'])}'"
            f" taught by {plain_text(report['teacher'])},"
            f" started {report['started'][:19].replace('T', ' ')}, {report['status']}",
            f"{len(report['demos'])} demos · {len(report['queries'])} queries:"
            f" {counts['yes']} yes, {counts['no']} no, {counts['skipped']} skipped,"
            f" {counts['unanswered']} open",
        ]
        if report["decision"] and report["metric"]:
            metric = report["metric"]
            lines.append(
                f"ε_NN {report['eps_nn']:.0%} → {report['decision']} metric"
                f" ({self.metric_display_name(metric['kind'])}, metric {metric['id']})"
            )
        for result in report["results"][-1:]:
            score = score_words(result["score"])
            lines.append(
                f"placed {plain_text(model_name(result['object_model']))} by"
                f" {plain_text(model_name(result['reference_model']))}:"
                f" loss {result['loss']:.3f}, {score}"
            )
            lines.append(PartsLine("searched with ", options_items(result["search_options"])))
        placed = report.get("placements", [])
        if placed:
            labels = sum(sum(p["labels"].values()) for p in placed)
            plural = "s" if len(placed) != 1 else ""
            lines.append(
                f"{len(placed)} scored placement{plural} kept as scene{plural},"
                f" {labels} labels to the demos"
            )
        return lines

    def session_queries(self, session_id: int) -> list[tuple[str, str, str, str, str]]:
        """(query, demo, neighbour scene, its relation in D, answer) rows of a session."""
        from teachbot.store.review import session_report

        return [
            (
                str(q["index"] + 1),
                str(q["demo_index"] + 1),
                plain_text(q["scene"]),
                plain_text(q["scene_relation"] or "—"),
                plain_text(q["answer"] or "·"),
            )
            for q in session_report(self.store, session_id)["queries"]
        ]

    def summary_lines(self, session: TeachingSession, summary: Any) -> tuple[list[str], list[str]]:
        """(what was saved, what the robot now knows) after `TeachingSession.finish`."""
        if summary is None:
            relation = plain_text(session.relation)
            return ([f"Session {session.id} '{relation}' is {session.state}."], [])
        labels = summary.labels
        saved = [
            f"Session {summary.session_id}: '{plain_text(summary.relation)}',"
            f" taught by {plain_text(session.teacher)}.",
            f"{len(summary.demo_ids)} demos joined the database.",
            f"{labels.get('teacher', 0)} labels from your answers and the demos,"
            f" {labels.get('implied', 0)} implied by them.",
        ]
        if summary.decision is not None and summary.eps_nn is not None:
            which = "the prior metric" if summary.decision == "prior" else "a local metric"
            saved.append(
                f"ε_NN {summary.eps_nn:.0%}: the placement used {which}"
                f" (metric {summary.metric_id})."
            )
        if summary.score is not None:
            saved.append(f"Your score of the placement: {score_words(summary.score)}.")
        else:
            saved.append("Finished without a placement.")
        scene_ids = self.store.scene_ids(in_database=True)
        relations = {r for r in self.store.scene_relations(scene_ids) if r}
        knows = [
            f"The robot now knows {len(scene_ids)} scenes of {len(relations)} relations,"
            f" '{plain_text(summary.relation)}' among them.",
            "[b]teachbot retrain[/b] re-learns the prior metric from every saved session.",
        ]
        return saved, knows

    # ------------------------------------------------------------------ placement

    def object_names(self) -> list[str]:
        """The built-in household library, for picking the new objects."""
        from teachbot.datasets.objects import HOUSEHOLD_OBJECTS

        return list(HOUSEHOLD_OBJECTS)

    def default_new_objects(self, session: TeachingSession) -> tuple[str, str]:
        """Two library objects to offer first: new ones, shaped like a demo's two.

        A bottle lying on a book suggests another long object on another flat one
        (`teachbot.datasets.resemblance`); the demos' families are never offered, and
        families the session's neighbours showed only when they resemble the demos' objects
        clearly better.
        """
        from teachbot.datasets.objects import model_family
        from teachbot.datasets.resemblance import suggest_new_pair

        shown = {model_family(q.scene.reference.model) for q in session.queries} | {
            model_family(q.scene.object.model) for q in session.queries
        }
        return suggest_new_pair(session.demos, self.object_names(), shown)

    def prepare_new_objects(self) -> None:
        """Analyse the library's shapes now (about a second, once per process), so that
        `default_new_objects` answers at once when the placement screen opens."""
        from teachbot.datasets.resemblance import library_candidates

        library_candidates(self.object_names())

    def unscored_result_line(self, session: TeachingSession) -> str | None:
        """The session's latest placement if it is still to be scored (after a resume)."""
        stored = self.unscored_result(session)
        return None if stored is None else stored[0]

    def unscored_result(self, session: TeachingSession) -> tuple[str, Scene, Any] | None:
        """(line, scene, summary) of the latest placement still to be scored, if any."""
        if session.state != "placed":
            return None
        results = self.store.results(session.id)
        if not results or results[-1]["score"] is not None:
            return None
        result = results[-1]
        line = (
            f"{model_name(result['object_model'])} placed by"
            f" {model_name(result['reference_model'])}, loss {result['loss']:.3f}"
        )
        scene = Scene(
            name="placement",
            reference=Placement(result["reference_model"], Pose.identity()),
            object=Placement(result["object_model"], Pose(**result["pose"])),
            relation=session.relation,
        )
        try:
            summary = summarize_scene(scene, preset=session.preset)
        except InputError:  # a mesh file that is gone: the line alone
            summary = None
        return line, scene, summary

    @staticmethod
    def display_name(spec: str) -> str:
        return model_name(spec)

    def place(
        self,
        session: TeachingSession,
        reference_spec: str,
        object_spec: str,
        search_options: SearchOptions | None,
        progress: Callable[[int, int], None] | None = None,
        cancel: threading.Event | None = None,
        stage: Callable[[Any], None] | None = None,
    ) -> Placed:
        """Search where the object goes next to the reference (`TeachingSession.imitate`).

        ``stage`` is told the search's phase (`teachbot.imitation.SearchStage`).
        """
        reference = load_model(reference_spec)
        obj = load_model(object_spec)
        search = session.imitate(
            reference, obj, search_options, progress=progress, cancel=cancel, stage=stage
        )
        if search.best is None:
            return Placed(search, None, None, reference_spec, object_spec)
        scene, summary = self.candidate_view(session, reference_spec, object_spec, search.best)
        return Placed(search, scene, summary, reference_spec, object_spec)

    def candidate_view(
        self, session: TeachingSession, reference_spec: str, object_spec: str, candidate: Any
    ) -> tuple[Scene, Any]:
        """The scene of one feasible pose, and its summary."""
        scene = Scene(
            name="placement",
            reference=Placement(reference_spec, Pose.identity()),
            object=Placement(object_spec, candidate.pose),
            relation=session.relation,
            source=f"session {session.id}",
        )
        return scene, summarize_scene(scene, preset=session.preset)

    def show_candidate(self, session: TeachingSession, candidate: Any) -> None:
        """Record that the teacher looks at ``candidate``: a score is about that pose."""
        session.show_result(candidate)
