"""Placement screen: pick two new objects, search where the object goes, score the result."""

from __future__ import annotations

import threading
from typing import Any, ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Input, Label, ProgressBar, Select, Static

from teachbot.errors import InputError
from teachbot.text import plain_text
from teachbot.tui.widgets import SceneCard

SCORES = {"1": (1.0, "good"), "5": (0.5, "half right"), "0": (0.0, "wrong")}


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


class PlacementScreen(Screen[None]):
    """Runs the pose search in a worker (cancellable) and takes the teacher's score."""

    AUTO_FOCUS = ""  # keys go to the screen's bindings until the teacher tabs
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("p", "place", "place"),
        Binding("escape", "cancel", "cancel"),
        Binding("1", "score('1')", "good"),
        Binding("5", "score('5')", "half"),
        Binding("0", "score('0')", "wrong"),
        Binding("question_mark", "help", "help"),
        Binding("q", "app.quit", "quit"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self._cancel: threading.Event | None = None
        self.result: Any = None
        self._scored = False
        self._stored: str | None = None  # an unscored placement from before a resume

    def compose(self) -> ComposeResult:
        backend = self.app.backend
        names = backend.object_names()
        choices = [(name, f"builtin:{name}") for name in names]
        reference, obj = backend.default_new_objects(self.app.session)
        yield Header()
        with Vertical(id="placement"):
            yield Static("", id="placement-title")
            yield from _model_row("reference", choices, reference)
            yield from _model_row("object", choices, obj)
            yield Static("", id="placement-status")
            with Horizontal(classes="progress-row"):
                yield ProgressBar(total=None, show_eta=True, id="search-bar")
                yield Label("", id="search-count")
            yield SceneCard("result", id="result-card")
            yield Static("", id="score-prompt")
        yield Footer()

    def on_mount(self) -> None:
        session = self.app.session
        self.query_one("#placement-title", Static).update(
            f"Place two [b]new[/b] objects so that [b]'{plain_text(session.relation)}'[/b] holds "
            "(tab moves between the choices)"
        )
        self.query_one("#search-bar", ProgressBar).display = False
        self.query_one("#result-card", SceneCard).display = False
        self.set_focus(None)  # keys go to the screen: p places, tab reaches the choices
        self._status("Choose the objects (or type mesh files, then enter), then [b]p[/b] places.")
        self._stored = self.app.backend.unscored_result_line(session)
        if self._stored is not None:
            self._status(
                f"Before you left: {self._stored}.  Score it, or [b]p[/b] to search again."
            )
            self.query_one("#score-prompt", Static).update(
                "Does it show the relation?  [b]1[/b] good  [b]5[/b] half right  [b]0[/b] wrong"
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
        self.result = None
        bar = self.query_one("#search-bar", ProgressBar)
        bar.display = True
        bar.update(total=None, progress=0)
        self.query_one("#search-count", Label).update("")
        self.query_one("#score-prompt", Static).update("")
        self.query_one("#result-card", SceneCard).display = False
        self._status(
            f"Searching where the {backend.display_name(object_spec)} goes… [b]esc[/b] cancels"
        )
        self.set_focus(None)

        def work() -> Any:
            return backend.place(
                session,
                reference_spec,
                object_spec,
                self.app.options.search_options,
                progress=self._progress_from_thread,
                cancel=cancel,
            )

        self.app.run_blocking(work, self.show_result, name="place", failed=self._search_failed)

    def _progress_from_thread(self, done: int, total: int) -> None:
        self.app.call_from_thread(self._show_progress, done, total)

    def _show_progress(self, done: int, total: int) -> None:
        self.query_one("#search-bar", ProgressBar).update(total=total, progress=done)
        self.query_one("#search-count", Label).update(f"{done:,} of {total:,} poses")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        # Enter in a file field places: "p" would be typed into the field.
        self.action_place()

    def _search_failed(self, exc: BaseException) -> None:
        self._cancel = None
        self.query_one("#search-bar", ProgressBar).display = False
        self._status("[red]The search failed.[/] Choose other objects and press [b]p[/b].")

    def on_unmount(self) -> None:
        if self._cancel is not None:  # quitting mid-search: let the worker thread stop
            self._cancel.set()

    def action_cancel(self) -> None:
        if self._cancel is None:
            self.set_focus(None)
            return
        self._cancel.set()
        self._status("Cancelling…")

    def show_result(self, placed: Any) -> None:
        """Show the best pose found (and in the viewer), then ask for a score."""
        self._cancel = None
        self.result = placed
        search = placed.search
        self.query_one("#search-bar", ProgressBar).display = False
        self.query_one("#search-count", Label).update("")
        if placed.summary is None:
            self._status(
                f"{'Cancelled' if search.cancelled else 'Done'}: no feasible pose among "
                f"{search.evaluated:,} evaluated.  Choose other objects and press [b]p[/b]."
            )
            return
        best = search.poses[0]
        how = "cancelled early, best so far" if search.cancelled else "best pose"
        self._status(
            f"{how}: loss {best.loss:.3f}, {search.evaluated:,} poses evaluated, "
            f"{len(search.poses)} feasible kept.  [b]p[/b] search again"
        )
        card = self.query_one("#result-card", SceneCard)
        card.display = True
        card.show(placed.summary, "result")
        self.query_one("#score-prompt", Static).update(
            "Does it show the relation?  [b]1[/b] good  [b]5[/b] half right  [b]0[/b] wrong"
        )
        self.app.show_in_viewer(
            lambda viewer: viewer.show_result(placed.scene, search.poses, "best placement")
        )

    def action_score(self, key: str) -> None:
        if self._cancel is not None:
            self.notify("A search is running; score its result when it is done.")
            return
        placed = self.result is not None and self.result.summary is not None
        if self._scored or not (placed or (self.result is None and self._stored)):
            self.notify("Place the objects first (p).")
            return
        value, words = SCORES[key]
        try:
            self.app.session.score(value)
        except InputError as exc:  # e.g. the session was finished elsewhere meanwhile
            self.notify(str(exc), severity="error")
            return
        self._scored = True
        self._status(f"Scored {words}; saving…")
        self.app.finish_session()

    def action_help(self) -> None:
        from teachbot.tui.screens.help import HelpScreen

        self.app.push_screen(HelpScreen())
