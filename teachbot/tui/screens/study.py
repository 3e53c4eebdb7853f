"""The study screens: blind scoring of each metric's placement, then the report.

`StudyScreen` shows one placement at a time (`teachbot.study.Study`, random order) with no
metric name anywhere: the teacher scores it good / half / wrong (g / h / w), and may first
say whether a person could have made it (y / n).  Only `StudyReportScreen`, once every
placement is scored, names the metrics.  `StudyApp` runs the two for ``teachbot study``.
"""

from __future__ import annotations

from typing import Any, ClassVar

from textual.app import App, ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Label

from teachbot.errors import InputError
from teachbot.tui.records import summarize_scene
from teachbot.tui.widgets import SceneCard

SCORE_KEYS = {"g": (1.0, "good"), "h": (0.5, "half"), "w": (0.0, "wrong")}


def _score_text(score: float | None) -> str:
    return {1.0: "good", 0.5: "half", 0.0: "wrong"}.get(score, "—")


class StudyScreen(Screen[None]):
    """One placement at a time, blind."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("g", "score('g')", "good"),
        Binding("h", "score('h')", "half"),
        Binding("w", "score('w')", "wrong"),
        Binding("y", "human(True)", "a person could have"),
        Binding("n", "human(False)", "no person would"),
        Binding("q", "app.quit", "quit (resumable)"),
    ]

    def __init__(self, study: Any, preset: str) -> None:
        super().__init__()
        self.study = study
        self.preset = preset
        self.human: bool | None = None

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="study"):
            yield Label("", id="study-progress")
            yield SceneCard("placement", id="study-card")
            yield Label("", id="study-human")
            yield Label(
                "Score it: g good · h half · w wrong.  Optional first: could a person have"
                " made this? y / n",
                id="study-help",
            )
            yield Label("", id="study-status")
        yield Footer()

    def on_mount(self) -> None:
        self.title = "teachbot study"
        self.sub_title = "blind: who made which placement is shown at the end"
        self._show()

    def _show(self) -> None:
        current = self.study.current
        if current is None:
            self.app.switch_screen(StudyReportScreen(self.study))
            return
        self.query_one("#study-progress", Label).update(
            f"Placement {current.position + 1} of {current.total}"
        )
        card = self.query_one("#study-card", SceneCard)
        card.show(summarize_scene(current.scene, preset=self.preset), title="placement")
        self._show_human()

    def _show_human(self) -> None:
        text = {None: "not answered", True: "yes", False: "no"}[self.human]
        self.query_one("#study-human", Label).update(f"Could a person have made this? {text}")

    def action_human(self, value: bool) -> None:
        self.human = value
        self._show_human()

    def action_score(self, key: str) -> None:
        value, name = SCORE_KEYS[key]
        try:
            self.study.score(value, self.human)
        except InputError as exc:
            self.query_one("#study-status", Label).update(str(exc))
            return
        self.query_one("#study-status", Label).update(f"scored {name}")
        self.human = None
        self._show()


class StudyReportScreen(Screen[None]):
    """The study revealed: which metric made each placement, and the scores so far."""

    BINDINGS: ClassVar[list[BindingType]] = [Binding("q", "app.quit", "quit")]

    def __init__(self, study: Any) -> None:
        super().__init__()
        self.study = study

    def compose(self) -> ComposeResult:
        yield Header()
        yield Label("This study, in the order shown:", id="report-title")
        yield DataTable(id="report-study", cursor_type="none")
        yield Label("Every saved study (Table II):", id="report-all-title")
        yield DataTable(id="report-all", cursor_type="none")
        yield Footer()

    def on_mount(self) -> None:
        from teachbot.metrics import DISPLAY_NAMES
        from teachbot.study import study_report

        self.title = "teachbot study — report"
        mine = self.query_one("#report-study", DataTable)
        mine.add_columns("#", "metric", "score", "by a person?")
        for row in self.study.reveal():
            human = {None: "—", True: "yes", False: "no"}[row["human"]]
            name = DISPLAY_NAMES.get(row["method"], row["method"])
            mine.add_row(str(row["position"] + 1), name, _score_text(row["score"]), human)
        table = self.query_one("#report-all", DataTable)
        table.add_columns("metric", "mean ± sem", "n", "paper (people)")
        for row in study_report(self.study.store)["methods"]:
            mean = "—" if row["mean"] is None else f"{row['mean']:.2f} ± {row['sem']:.2f}"
            paper = "—" if row["paper"] is None else f"{row['paper']:.2f}"
            table.add_row(row["name"], mean, str(row["n"]), paper)


class StudyApp(App[None]):
    """``teachbot study``: score the placements, then see the report."""

    CSS = "#study-card { height: auto; } DataTable { height: auto; }"

    def __init__(self, study: Any, preset: str) -> None:
        super().__init__()
        self.study = study
        self.preset = preset

    def on_mount(self) -> None:
        self.push_screen(StudyScreen(self.study, self.preset))
