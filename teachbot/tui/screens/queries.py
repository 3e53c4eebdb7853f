"""Queries screen: the teacher answers, for each nearest neighbour, "same relation as the demo?"."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Static

from teachbot.errors import InputError
from teachbot.tui.records import middle_ellipsis
from teachbot.tui.widgets import AnswerTable, QueryProgress, SceneCard, answer_text


def eps_text(session: Any) -> str:
    """ε_NN so far, as the teacher reads it."""
    if session.eps_nn is None:
        return "ε_NN so far —"
    counts = session.counts
    return f"ε_NN so far {session.eps_nn:.0%} ({counts['yes']} of {counts['yes'] + counts['no']})"


class QueriesScreen(Screen[None]):
    """Demo and neighbour side by side; y / n / s / u, and the answers so far."""

    AUTO_FOCUS = ""  # keys go to the screen's bindings until the teacher tabs
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("y,a", "answer(True)", "yes"),
        Binding("n,x", "answer(False)", "no"),
        Binding("s,space", "skip", "skip"),
        Binding("u,backspace", "undo", "undo"),
        Binding("tab", "change", "change"),
        Binding("escape", "back_to_query", "back", show=False),
        Binding("enter", "decide", "decide", show=False),
        Binding("question_mark", "help", "help"),
        Binding("q", "app.quit", "quit"),
    ]

    _changing = False  # the answers list has the keys: the cards show the picked query

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="queries"):
            yield QueryProgress(id="query-progress")
            with Horizontal(id="cards"):
                yield SceneCard("demo", id="demo-card")
                yield SceneCard("neighbour", id="neighbour-card")
            yield Static("", id="question")
            yield AnswerTable(id="answers")
        yield Footer()

    def on_mount(self) -> None:
        self.refresh_view()
        self.set_focus(None)

    @property
    def session(self) -> Any:
        return self.app.session

    # ------------------------------------------------------------------ display

    def refresh_view(self, keep_cursor: bool = False) -> None:
        """Show the current query, the progress and the answers so far."""
        session = self.session
        queries = session.queries
        current = session.current
        answered = session.counts["total"] - session.counts["unanswered"]
        position = (current.index + 1) if current is not None else len(queries)
        self.query_one(QueryProgress).show(position, len(queries), answered, eps_text(session))
        question = self.query_one("#question", Static)
        relation = middle_ellipsis(session.relation, 36)  # the question stays on one line
        if current is not None:
            self.show_query(current)
            question.update(f"Does the [b]neighbour[/b] show [b]'{relation}'[/b] like the demo?")
        else:
            question.update(
                f"All {len(queries)} queries answered.  [b]enter[/b] decide  "
                "[b]u[/b] undo  [b]tab[/b] change an answer"
            )
        rows = [
            (q.index + 1, f"{q.demo_index + 1}", self._objects(q), answer_text(q.answer))
            for q in queries
            if q.answer is not None
        ]
        table = self.query_one(AnswerTable)
        table.show(rows, keep_cursor=keep_cursor)
        number = table.selected_query() if self._changing else None
        if number is not None:  # changing an answer: keep showing the picked query
            self.show_query(queries[number - 1], picked=True)
            question.update(
                f"Query {number}: does the [b]neighbour[/b] show [b]'{relation}'[/b]?"
                "  [b]y[/b] / [b]n[/b] change  [b]esc[/b] back"
            )

    def show_query(self, query: Any, picked: bool = False) -> None:
        """Show ``query``'s demo and neighbour in the cards (and in the 3-D view)."""
        session, backend = self.session, self.app.backend
        demo = session.demos[query.demo_index]
        demo_title = f"demo {query.demo_index + 1} of {len(session.demos)}"
        neighbour_title = f"neighbour {query.rank + 1} of demo {query.demo_index + 1}"
        if picked:
            neighbour_title = f"query {query.index + 1}: {neighbour_title}"
        demo_id = session.demo_ids[query.demo_index]
        self.query_one("#demo-card", SceneCard).show(
            backend.stored_summary(demo, demo_id, session.preset), demo_title
        )
        self.query_one("#neighbour-card", SceneCard).show(
            backend.stored_summary(query.scene, query.scene_id, session.preset), neighbour_title
        )
        self.app.show_in_viewer(
            lambda viewer: viewer.show_pair(demo, query.scene, demo_title, neighbour_title)
        )

    def on_data_table_row_highlighted(self, event: AnswerTable.RowHighlighted) -> None:
        # While the teacher is changing answers, the cards show the picked query's scenes.
        table = self.query_one(AnswerTable)
        if not self._changing:
            return
        number = table.selected_query()
        if number is not None:
            self.show_query(self.session.queries[number - 1], picked=True)

    def _objects(self, query: Any) -> str:
        summary = self.app.backend.stored_summary(query.scene, query.scene_id, self.session.preset)
        return middle_ellipsis(f"{summary.object} by the {summary.reference}", 36)

    # ------------------------------------------------------------------ actions

    def _apply(self, change: Callable[[], Any], keep_cursor: bool = False) -> None:
        """Apply a change to the session (committed at once) and show the result."""
        try:
            change()
        except InputError as exc:  # e.g. the session was finished in another window
            self.notify(str(exc), severity="error")
            return
        self.refresh_view(keep_cursor=keep_cursor)

    def action_answer(self, yes: bool) -> None:
        table = self.query_one(AnswerTable)
        if table.has_focus:
            number = table.selected_query()
            if number is None:
                return
            self._apply(lambda: self.session.answer(yes, index=number - 1), keep_cursor=True)
            return
        if self.session.current is None:
            self.notify("Every query is answered: enter to decide, tab to change one.")
            return
        self._apply(lambda: self.session.answer(yes))

    def action_skip(self) -> None:
        if self.session.current is None:
            return
        self._apply(self.session.skip)

    def action_undo(self) -> None:
        if not any(q.answer is not None for q in self.session.queries):
            self.notify("Nothing to undo.")
            return
        self._apply(self.session.undo)

    def action_change(self) -> None:
        table = self.query_one(AnswerTable)
        if table.has_focus:
            self.action_back_to_query()
        elif table.row_count:
            self._changing = True
            table.can_focus = True
            table.focus()
            number = table.selected_query()
            if number is not None:
                self.show_query(self.session.queries[number - 1], picked=True)
            self.notify("↑ ↓ pick, y / n change, esc back", timeout=3)

    def action_back_to_query(self) -> None:
        # The answers list takes the keys only while the teacher is changing an answer.
        self._changing = False
        self.set_focus(None)
        self.query_one(AnswerTable).can_focus = False
        self.refresh_view(keep_cursor=True)

    def action_decide(self) -> None:
        if not self.session.finished_asking:
            self.notify("Answer (or skip) every query first.")
            return
        self.app.show_decision()

    def action_help(self) -> None:
        from teachbot.tui.screens.help import HelpScreen

        self.app.push_screen(HelpScreen())
