"""Review screen: past and unfinished sessions, as `teachbot sessions` lists them."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Static

from teachbot.text import plain_text
from teachbot.tui.records import score_words
from teachbot.tui.widgets import FitLines


class ReviewScreen(Screen[None]):
    """A table of sessions; the highlighted one's details below it."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape,b", "back", "back"),
        Binding("enter", "open", "show queries", show=True),
        Binding("r", "resume", "resume this one"),
        Binding("q", "app.quit", "quit"),
    ]

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="review"):
            yield Static(
                "[b]Past sessions[/b] — ↑ ↓ pick one, enter shows its queries", id="review-title"
            )
            yield DataTable(id="session-table", cursor_type="row", zebra_stripes=True)
            yield FitLines(id="session-details")
        yield Footer()

    def on_mount(self) -> None:
        self.rows = self.app.backend.past_sessions()
        table = self.query_one("#session-table", DataTable)
        table.add_columns(
            "id", "relation", "teacher", "status", "answered", "ε_NN", "metric", "score"
        )
        for row in self.rows:
            table.add_row(
                str(row.id),
                plain_text(row.relation),
                plain_text(row.teacher),
                plain_text(row.status),
                f"{row.answered}/{row.queries}",
                "—" if row.eps_nn is None else f"{row.eps_nn:.0%}",
                plain_text(row.decision or "—"),
                "—" if row.score is None else score_words(row.score),
                key=str(row.id),
            )
        if not self.rows:
            self.query_one("#session-details", FitLines).set_lines(
                ["No sessions yet: teach a relation from the start screen."]
            )
        table.focus()

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.row_key is None or event.row_key.value is None:
            return
        lines = self.app.backend.session_lines(int(event.row_key.value))
        self.query_one("#session-details", FitLines).set_lines(lines)

    def _selected(self):
        table = self.query_one("#session-table", DataTable)
        if not self.rows:
            return None
        return self.rows[table.cursor_row]

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.action_open()

    def action_open(self) -> None:
        from teachbot.tui.screens.session_detail import SessionDetailScreen

        row = self._selected()
        if row is not None:
            self.app.push_screen(SessionDetailScreen(row.id))

    def action_resume(self) -> None:
        row = self._selected()
        if row is None or row.status == "finished":
            self.notify("Only an unfinished session can be resumed.")
            return
        self.app.resume_session(row.id)

    def action_back(self) -> None:
        self.app.pop_screen()
