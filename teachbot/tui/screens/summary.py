"""Summary screen: what the session saved and what the robot now knows."""

from __future__ import annotations

from typing import Any, ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Static


class SummaryScreen(Screen[None]):
    """Shown once a session is finished and saved."""

    AUTO_FOCUS = ""  # keys go to the screen's bindings until the teacher tabs
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("enter", "again", "teach another"),
        Binding("v", "review", "past sessions"),
        Binding("q", "app.quit", "quit"),
    ]

    def __init__(self, summary: Any) -> None:
        super().__init__()
        self.summary = summary

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="summary"):
            yield Static("[b green]Saved.[/]", id="summary-title")
            yield Static("", id="summary-saved")
            yield Static("", id="summary-knows")
        yield Footer()

    def on_mount(self) -> None:
        backend = self.app.backend
        saved, knows = backend.summary_lines(self.app.session, self.summary)
        self.query_one("#summary-saved", Static).update("\n".join(saved))
        self.query_one("#summary-knows", Static).update("\n".join(knows))

    def action_again(self) -> None:
        self.app.new_session()

    def action_review(self) -> None:
        from teachbot.tui.screens.review import ReviewScreen

        self.app.push_screen(ReviewScreen())
