"""Placement screen: pick two new objects, search where the object goes, score the result.

The search runs in a thread worker.  It reports into a small shared record (no call into
the event loop per chunk, so keys stay responsive), and a timer shows it a few times a
second: the phase in words, poses so far, time left while describing, and the elapsed
time, so the line changes at least once a second until the result.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Input, Label, ProgressBar, Select, Static

from teachbot.errors import InputError
from teachbot.text import clean_text
from teachbot.tui.records import SCORE_WORDS
from teachbot.tui.widgets import FitLabel, SceneCard

SCORES = {"g": 1.0, "h": 0.5, "w": 0.0}
SCORE_PROMPT = (
    "Does it show the relation?  [b]g[/b] good (1)  [b]h[/b] half right (½)  [b]w[/b] wrong (0)"
)
TICK_SECONDS = 0.2
PHASE_WORDS = {
    "start": "preparing the search (objects, tilts)",
    "grid": "describing poses on the grid",
    "upright": "describing upright poses",
    "refine": "refining the best poses",
    "rest": "resting poses on the reference and the table",
    "feasible": "checking poses",
}
PHASE_STATUS = {
    "feasible": "each pose in order of loss is settled onto its support and checked for"
    " collisions and that it stands",
}


def _model_row(role: str, choices: list[tuple[str, str]], value: str) -> ComposeResult:
    """One row to pick the reference or the object: a built-in model, or a mesh file."""
    with Horizontal(classes="field-row"):
        yield Label(role, classes="field-label")
        yield Select(
            choices,
            value=value,
            allow_blank=False,
            compact=True,
            type_to_search=False,
            id=f"{role}-choice",
        )
        yield Label(" or file ", classes="or-label")
        yield Input(placeholder="mesh file", id=f"{role}-file", compact=True)


def _seconds(value: float) -> str:
    value = max(0.0, value)
    if value < 60:
        return f"{value:.0f} s"
    return f"{int(value // 60)} min {int(value % 60):02d} s"


@dataclass
class SearchWatch:
    """What the search thread last reported (written there, read by the screen's timer)."""

    started: float
    phase: str = "start"
    done: int = 0
    total: int = 0
    found: int = 0
    wanted: int = 0
    described_at: float | None = None  # when the first pose was described
    described: int = 0
    phase_started: float = 0.0
    phase_done: int = 0
    cancelled_at: float | None = None

    def progress(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.described_at is None:
            self.described_at, self.described = now, done
        self.done, self.total = done, total

    def stage(self, stage: Any) -> None:
        if stage.phase != self.phase:
            self.phase_started, self.phase_done = time.perf_counter(), stage.done
        self.phase, self.found, self.wanted = stage.phase, stage.found, stage.wanted
        if stage.phase == "feasible" or self.total == 0:
            self.done, self.total = stage.done, stage.total

    def line(self, now: float) -> str:
        """The progress line: phase, counts, time left while describing, time so far."""
        elapsed = _seconds(now - self.started)
        words = PHASE_WORDS.get(self.phase, self.phase)
        if self.phase == "start":
            return f"{words} · {elapsed}"
        if self.phase == "feasible":
            # The walk stops once it has what it wants: the rest is an upper bound.
            left = ""
            checked = self.done - self.phase_done
            if checked > 0:
                rate = checked / max(now - self.phase_started, 1e-6)
                left = f" · ≤ {_seconds((self.total - self.done) / rate)} left"
            return (
                f"{words}: {self.found} of {self.wanted} found, {self.done:,} of"
                f" {self.total:,}{left} · {elapsed}"
            )
        left = ""
        if self.described_at is not None and self.done > self.described and self.total:
            rate = (self.done - self.described) / max(now - self.described_at, 1e-6)
            left = f" · about {_seconds((self.total - self.done) / rate)} left"
        return f"{words}: {self.done:,} of {self.total:,}{left} · {elapsed}"

    def status(self) -> str:
        """What the phase does, for the status line (empty when the progress line says it)."""
        return PHASE_STATUS.get(self.phase, "")


class PlacementScreen(Screen[None]):
    """Runs the pose search in a worker (cancellable), browses its poses, takes the score."""

    AUTO_FOCUS = ""  # keys go to the screen's bindings until the teacher tabs
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("p", "place", "place"),
        Binding("escape", "cancel", "cancel"),
        Binding("g", "score('g')", "good"),
        Binding("h", "score('h')", "half", show=False),
        Binding("w", "score('w')", "wrong", show=False),
        Binding("right,right_square_bracket", "browse(1)", "next pose"),
        Binding("left,left_square_bracket", "browse(-1)", "previous", show=False),
        Binding("f", "finish", "finish"),
        Binding("question_mark", "help", "help"),
        Binding("q", "app.quit", "quit"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self._cancel: threading.Event | None = None
        self.watch: SearchWatch | None = None
        self.result: Any = None
        self.shown_index = 0
        self._scored = False
        self._stored: str | None = None  # an unscored placement from before a resume
        self.cancel_seconds: float | None = None  # esc → result on screen, last cancel
        self._object_name = ""
        self._phase_shown = ""

    def compose(self) -> ComposeResult:
        backend = self.app.backend
        names = backend.object_names()
        choices = [(name, f"builtin:{name}") for name in names]
        reference, obj = backend.default_new_objects(self.app.session)
        yield Header()
        with Vertical(id="placement"):
            yield FitLabel("", id="placement-title")
            yield from _model_row("reference", choices, reference)
            yield from _model_row("object", choices, obj)
            yield Static("", id="placement-status")
            with Horizontal(classes="progress-row", id="search-row"):
                yield ProgressBar(total=None, show_eta=False, id="search-bar")
            yield FitLabel("", id="search-line")
            with Horizontal(id="placement-cards"):
                yield SceneCard("demo 1", id="demo-card")
                yield SceneCard("placement", id="result-card")
            yield Static("", id="score-prompt")
        yield Footer()

    def on_mount(self) -> None:
        session = self.app.session
        self.query_one("#placement-title", FitLabel).set_text(
            f"Place two new objects so that '{clean_text(session.relation)}' holds", style="bold"
        )
        self.query_one("#search-row").display = False
        self.query_one("#search-line").display = False
        self._show_demo()
        self.query_one("#result-card", SceneCard).show(None, "placement: not searched yet")
        self.set_focus(None)  # keys go to the screen: p places, tab reaches the choices
        self._status(
            "Choose the objects (tab; or type mesh files, then enter), then [b]p[/b] places."
            "  [b]f[/b] finishes without placing."
        )
        stored = self.app.backend.unscored_result(session)
        self._stored = None if stored is None else stored[0]
        if stored is not None:
            self.query_one("#result-card", SceneCard).show(
                stored[2], "placement shown before you left"
            )
            self._status(
                f"Before you left: {self._stored}.  Score it, or [b]p[/b] to search again."
            )
            self.query_one("#score-prompt", Static).update(SCORE_PROMPT)
        self.set_interval(TICK_SECONDS, self._tick)

    def _show_demo(self) -> None:
        session, backend = self.app.session, self.app.backend
        if not session.demos:
            return
        summary = backend.stored_summary(session.demos[0], session.demo_ids[0], session.preset)
        self.query_one("#demo-card", SceneCard).show(
            summary, f"demo 1 of {len(session.demos)}: '{session.relation}'"
        )

    def _status(self, text: str) -> None:
        self.query_one("#placement-status", Static).update(text)

    def _spec(self, which: str) -> str:
        path = self.query_one(f"#{which}-file", Input).value.strip()
        return path or str(self.query_one(f"#{which}-choice", Select).value)

    # ------------------------------------------------------------------ search

    def action_place(self) -> None:
        if self._cancel is not None:
            self.notify("A search is running; esc cancels it.")
            return
        if self._scored:
            return
        reference_spec, object_spec = self._spec("reference"), self._spec("object")
        session, backend = self.app.session, self.app.backend
        self._cancel = cancel = threading.Event()
        self.watch = watch = SearchWatch(started=time.perf_counter())
        self.result = None
        self._stored = None
        bar = self.query_one("#search-bar", ProgressBar)
        self.query_one("#search-row").display = True
        self.query_one("#search-line").display = True
        bar.update(total=None, progress=0)
        self.query_one("#score-prompt", Static).update("")
        self.query_one("#result-card", SceneCard).show(None, "placement: searching…")
        self._object_name = backend.display_name(object_spec)
        self._phase_shown = ""
        self._tick()
        self.set_focus(None)

        def work() -> Any:
            return backend.place(
                session,
                reference_spec,
                object_spec,
                self.app.options.search_options,
                progress=watch.progress,
                cancel=cancel,
                stage=watch.stage,
            )

        self.app.run_blocking(
            work,
            lambda placed: self._search_done(watch, placed),
            name="place",
            failed=lambda exc: self._search_failed(watch, exc),
        )

    def _search_done(self, watch: SearchWatch, placed: Any) -> None:
        # A search the teacher cancelled and then replaced by a new one: nothing to show.
        if watch is self.watch:
            self.show_result(placed)

    def _tick(self) -> None:
        watch = self.watch
        if watch is None or self._cancel is None:
            return
        now = time.perf_counter()
        bar = self.query_one("#search-bar", ProgressBar)
        if watch.total:
            bar.update(total=watch.total, progress=watch.done)
        line = watch.line(now)
        if watch.cancelled_at is not None:
            line = f"cancelling… {line}"
        self.query_one("#search-line", FitLabel).set_text(line)
        if watch.cancelled_at is None and watch.phase != self._phase_shown:
            self._phase_shown = watch.phase
            explained = watch.status()
            self._status(
                f"Searching where the {self._object_name} goes"
                + (f": {explained}." if explained else "…")
                + "  [b]esc[/b] cancels"
            )

    def on_input_submitted(self, event: Input.Submitted) -> None:
        # Enter in a file field places: "p" would be typed into the field.
        self.action_place()

    def _search_failed(self, watch: SearchWatch, exc: BaseException) -> None:
        if watch is not self.watch:
            return
        self._cancel = None
        self.query_one("#search-row").display = False
        self.query_one("#search-line").display = False
        self._status("[red]The search failed.[/] Choose other objects and press [b]p[/b].")

    def on_unmount(self) -> None:
        if self._cancel is not None:  # quitting mid-search: let the worker thread stop
            self._cancel.set()

    def action_cancel(self) -> None:
        """Stop the search; the screen is the teacher's again at once.

        The search thread stops at its next check (between chunks of poses, before each
        pose of the feasibility walk, within the drop of settling), and its best pose so
        far is shown when it arrives — unless the teacher has started another search
        meanwhile.
        """
        if self._cancel is None:
            self.set_focus(None)
            return
        self._cancel.set()
        self._cancel = None
        watch = self.watch
        if watch is not None and watch.cancelled_at is None:
            watch.cancelled_at = time.perf_counter()
        self.query_one("#search-row").display = False
        self.query_one("#search-line").display = False
        self._status(
            "Search cancelled.  [b]p[/b] searches again, [b]f[/b] finishes without placing."
        )
        self.query_one("#result-card", SceneCard).show(None, "placement: cancelled")
        if watch is not None:
            self.cancel_seconds = time.perf_counter() - watch.cancelled_at

    def show_result(self, placed: Any) -> None:
        """Show the best pose found (and in the viewer), then ask for a score."""
        watch = self.watch
        self._cancel = None
        self.result = placed
        self.shown_index = 0
        search = placed.search
        self.query_one("#search-row").display = False
        self.query_one("#search-line").display = False
        seconds = _seconds(search.seconds)
        stopped = ""
        if search.cancelled and watch is not None and watch.cancelled_at is not None:
            stopped = f" (it stopped {time.perf_counter() - watch.cancelled_at:.1f} s after esc)"
        if placed.summary is None:
            if search.cancelled:
                self._status(
                    f"Search cancelled{stopped} ({seconds} in all): no feasible pose found"
                    " before it stopped.  [b]p[/b] searches again, [b]f[/b] finishes"
                    " without placing."
                )
            else:
                self._status(
                    f"No feasible pose among {search.evaluated:,} evaluated ({seconds})."
                    "  Choose other objects and press [b]p[/b], or [b]f[/b] finishes"
                    " without placing."
                )
            self.query_one("#result-card", SceneCard).show(None, "placement: none")
            return
        how = f"Search cancelled{stopped}; best pose so far" if search.cancelled else "Best pose"
        unlike = (
            ""
            if search.matched
            else "  No pose rests as the demos' objects did (touching, covering, hanging"
            " over): these are the closest others."
        )
        self._status(
            f"{how} of {len(search.poses)} feasible ({search.evaluated:,} poses, {seconds})."
            f"{unlike}  [b]→[/b] / [b]←[/b] browse  [b]p[/b] search again"
        )
        self._show_candidate(0)

    def _show_candidate(self, index: int) -> None:
        placed = self.result
        poses = placed.search.poses
        self.shown_index = index
        candidate = poses[index]
        if index == 0:
            scene, summary = placed.scene, placed.summary
        else:
            scene, summary = self.app.backend.candidate_view(
                self.app.session, placed.reference_spec, placed.object_spec, candidate
            )
        title = f"placement {index + 1} of {len(poses)} · loss {candidate.loss:.3f}"
        self.query_one("#result-card", SceneCard).show(summary, title)
        self.query_one("#score-prompt", Static).update(SCORE_PROMPT)
        caption = "best placement" if index == 0 else f"placement {index + 1} of {len(poses)}"
        self.app.show_in_viewer(lambda viewer: viewer.show_result(scene, poses, caption))

    def action_browse(self, step: int) -> None:
        placed = self.result
        if self._cancel is not None or placed is None or placed.summary is None:
            return
        count = len(placed.search.poses)
        index = (self.shown_index + step) % count
        try:
            self.app.backend.show_candidate(self.app.session, placed.search.poses[index])
        except InputError as exc:
            self.notify(str(exc), severity="error")
            return
        self._show_candidate(index)

    def action_score(self, key: str) -> None:
        if self._cancel is not None:
            self.notify("A search is running; score its result when it is done.")
            return
        placed = self.result is not None and self.result.summary is not None
        if self._scored or not (placed or (self.result is None and self._stored)):
            self.notify("Place the objects first (p).")
            return
        value = SCORES[key]
        try:
            self.app.session.score(value)
        except InputError as exc:  # e.g. the session was finished elsewhere meanwhile
            self.notify(str(exc), severity="error")
            return
        self._scored = True
        self._status(f"Scored {SCORE_WORDS[value]}; saving…")
        self.app.finish_session()

    def action_finish(self) -> None:
        """Save the session without a placement: its demos and answers join the database."""
        if self._cancel is not None:
            self.notify("A search is running; esc cancels it first.")
            return
        if self._scored:
            return
        self._scored = True
        self._status("Finishing without a placement; saving…")
        self.app.finish_session()

    def action_help(self) -> None:
        from teachbot.tui.screens.help import HelpScreen

        self.app.push_screen(HelpScreen())
