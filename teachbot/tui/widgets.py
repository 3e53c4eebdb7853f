"""Widgets shared by the teaching app's screens.

They only display state handed to them (a `SceneSummary`, a session's queries) and never
compute anything about relations themselves.
"""

from __future__ import annotations

from collections.abc import Sequence

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Label, ProgressBar, Sparkline

from teachbot.text import plain_text
from teachbot.tui.records import SceneSummary

_HISTOGRAM_LABELS = {"theta": "θ", "phi": "φ", "distance": "d"}
ANSWER_TEXT = {True: "yes", False: "no", None: "·", "skipped": "skipped"}


def answer_text(answer: object) -> str:
    """How an answer reads in lists: yes / no / skipped / · (not answered yet)."""
    if answer is True or answer is False or answer is None:
        return ANSWER_TEXT[answer]
    return "skipped"


class SceneCard(Vertical):
    """A compact text summary of one scene: objects, relative position, histograms.

    Parameters
    ----------
    title : str
        The card's heading ("demo", "neighbour", ...).
    """

    DEFAULT_CLASSES = "scene-card"

    def __init__(self, title: str, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self._title = title

    def compose(self) -> ComposeResult:
        yield Label(self._title, classes="card-title")
        yield Label("", classes="card-objects")
        yield Label("", classes="card-offset")
        for block, symbol in _HISTOGRAM_LABELS.items():
            with Horizontal(classes="histogram-row"):
                yield Label(symbol, classes="histogram-label")
                yield Sparkline([], classes=f"histogram histogram-{block}")

    def show(self, summary: SceneSummary | None, title: str | None = None) -> None:
        """Display ``summary`` (or clear the card when it is ``None``)."""
        if title is not None:
            self._title = title
        self.query_one(".card-title", Label).update(self._title)
        objects = self.query_one(".card-objects", Label)
        offset = self.query_one(".card-offset", Label)
        if summary is None:
            objects.update("")
            offset.update("")
            for block in _HISTOGRAM_LABELS:
                self.query_one(f".histogram-{block}", Sparkline).data = []
            return
        objects.update(
            f"{plain_text(summary.reference)} ← {plain_text(summary.object)}"
            f"  [dim]{plain_text(summary.name)}[/]"
        )
        x, y, z = summary.offset
        offset.update(f"at x {x:+.2f}  y {y:+.2f}  z {z:+.2f} m")
        for block in _HISTOGRAM_LABELS:
            self.query_one(f".histogram-{block}", Sparkline).data = list(
                summary.histograms.get(block, [])
            )


class QueryProgress(Vertical):
    """ "query 5 of 19" with a progress bar, and ε_NN so far."""

    def compose(self) -> ComposeResult:
        with Horizontal(classes="progress-row"):
            yield Label("", id="query-count")
            yield ProgressBar(show_eta=False, show_percentage=False, id="query-bar")
            yield Label("", id="eps-so-far")

    def show(self, position: int, total: int, answered: int, eps_text: str) -> None:
        """Show the position of the current query and the running ε_NN text."""
        self.query_one("#query-count", Label).update(f"query {position} of {total}")
        self.query_one("#query-bar", ProgressBar).update(total=max(total, 1), progress=answered)
        self.query_one("#eps-so-far", Label).update(eps_text)


class AnswerTable(DataTable):
    """The answers given so far; a highlighted row can be changed with y / n.

    It takes the focus (and so the keys) only while the teacher is changing an answer.
    """

    can_focus = False

    def on_mount(self) -> None:
        self.cursor_type = "row"
        self.zebra_stripes = True
        self.add_columns("query", "demo", "neighbour", "answer")

    def show(self, rows: Sequence[tuple[int, str, str, str]], keep_cursor: bool = False) -> None:
        """Replace the rows by ``rows`` = (query number, demo, neighbour, answer)."""
        row_before = self.cursor_row
        self.clear()
        for number, demo, neighbour, answer in rows:
            self.add_row(str(number), demo, neighbour, answer, key=str(number))
        if rows:
            target = min(row_before, len(rows) - 1) if keep_cursor else len(rows) - 1
            self.move_cursor(row=target)

    def selected_query(self) -> int | None:
        """The query number of the highlighted row, if any."""
        if self.row_count == 0:
            return None
        return int(self.get_row_at(self.cursor_row)[0])
