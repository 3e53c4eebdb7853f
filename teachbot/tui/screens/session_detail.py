"""One past session in full: its summary and every query with the teacher's answer."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header

from teachbot.tui.widgets import FitLines


class SessionDetailScreen(Screen[None]):
    """Opened with enter on the review screen; esc goes back."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape,b", "app.pop_screen", "back"),
        Binding("q", "app.quit", "quit"),
    ]

    def __init__(self, session_id: int) -> None:
        super().__init__()
        self.session_id = session_id

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="session-detail"):
            yield FitLines(id="detail-lines")
            yield DataTable(id="detail-queries", cursor_type="row", zebra_stripes=True)
        yield Footer()

    def on_mount(self) -> None:
        backend = self.app.backend
        self.query_one("#detail-lines", FitLines).set_lines(backend.session_lines(self.session_id))
        table = self.query_one("#detail-queries", DataTable)
        table.add_columns("query", "demo", "neighbour", "its relation", "answer")
        for row in backend.session_queries(self.session_id):
            table.add_row(*row)
        table.focus()
