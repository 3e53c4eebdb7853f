"""Widgets shared by the teaching app's screens.

They only display state handed to them (a `SceneSummary`, a session's queries) and never
compute anything about relations themselves.
"""

from __future__ import annotations

from collections.abc import Sequence

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Label, ProgressBar, Static

from teachbot.text import clean_text
from teachbot.tui.pictures import ScenePicture
from teachbot.tui.records import (
    PartsLine,
    SceneSummary,
    cells_prefix,
    ellipsis_split,
    middle_ellipsis,
)

_CARD_LINES = ("objects", "reference", "words")
ANSWER_TEXT = {True: "yes", False: "no", None: "·", "skipped": "skipped"}


def answer_text(answer: object) -> str:
    """How an answer reads in lists: yes / no / skipped / · (not answered yet)."""
    if answer is True or answer is False or answer is None:
        return ANSWER_TEXT[answer]
    return "skipped"


class FitLabel(Static):
    """One line of plain text that never wraps: too long, it is shortened in the middle (…).

    Names are shown as text, never as markup (they come from people and files).
    """

    DEFAULT_CSS = "FitLabel { height: 1; width: 1fr; }"

    def __init__(self, text: str = "", *, style: str = "", **kwargs) -> None:
        super().__init__("", **kwargs)
        self._text = text
        self._style = style

    @property
    def text(self) -> str:
        """The whole text (what is shown may be shortened)."""
        return self._text

    def set_text(self, text: str, style: str | None = None) -> None:
        self._text = text
        if style is not None:
            self._style = style
        self.refresh()

    def render(self) -> Text:
        width = self.content_size.width or len(self._text)
        return Text(middle_ellipsis(self._text, width), style=self._style, no_wrap=True)


class FitLines(Static):
    """Lines of markup that never wrap: a line too long is shortened in the middle (…).

    For texts made with `teachbot.text.plain_text` (names escaped), several to a widget; a
    `PartsLine` is plain text, shortened part by part (`PartsLine.fit`).
    """

    DEFAULT_CSS = "FitLines { height: auto; width: 1fr; }"

    def __init__(self, lines: Sequence[str] = (), **kwargs) -> None:
        super().__init__("", **kwargs)
        self._lines = list(lines)

    @property
    def lines(self) -> list[str]:
        """The whole lines, as markup (what is shown may be shortened)."""
        return list(self._lines)

    def set_lines(self, lines: Sequence[str]) -> None:
        self._lines = list(lines)
        self.refresh(layout=True)

    def render(self) -> Text:
        width = self.content_size.width
        shown = Text("\n").join(
            Text(line.fit(width) if width else line)
            if isinstance(line, PartsLine)  # plain text, shortened part by part
            else _fit(Text.from_markup(line), width)
            for line in self._lines
        )
        shown.no_wrap = True
        return shown


def _fit(text: Text, width: int) -> Text:
    """``text`` (styles kept) shortened to ``width`` cells in the middle, as `middle_ellipsis`."""
    if width <= 0 or text.cell_len <= width:
        return text
    head, tail = ellipsis_split(width)
    plain = text.plain
    ending = cells_prefix(plain[::-1], tail)
    return Text.assemble(
        text[: cells_prefix(plain, head)], "…", text[len(plain) - ending :] if ending else ""
    )


class SceneCard(Vertical):
    """One scene for the teacher: its picture, its objects and, in words, how they relate.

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
        yield FitLabel(self._title, style="bold", classes="card-title")
        yield ScenePicture(classes="card-picture")
        yield FitLabel("", classes="card-objects")
        yield FitLabel("", classes="card-reference")
        yield FitLabel("", classes="card-words")

    def show(self, summary: SceneSummary | None, title: str | None = None) -> None:
        """Display ``summary`` (or clear the card when it is ``None``)."""
        if title is not None:
            self._title = title
        self.query_one(".card-title", FitLabel).set_text(self._title)
        lines = [self.query_one(f".card-{part}", FitLabel) for part in _CARD_LINES]
        picture = self.query_one(ScenePicture)
        if summary is None:
            for line in lines:
                line.set_text("")
            picture.show(None)
            return
        texts = (
            f"red: {clean_text(summary.object)} — {summary.tilt}",
            f"blue: {clean_text(summary.reference)} — the reference",
            summary.contact,
        )
        for line, text in zip(lines, texts, strict=True):
            line.set_text(text)
        picture.show(summary.scene)

    @property
    def words(self) -> str:
        """The card's text lines, as shown in full (for tests and screen readers)."""
        return "\n".join(label.text for label in self.query(FitLabel))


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
