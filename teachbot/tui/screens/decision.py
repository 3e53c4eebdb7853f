"""Decision screen: ε_NN against the threshold — keep the prior metric or learn a local one."""

from __future__ import annotations

from typing import Any, ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Label, ProgressBar, Static

from teachbot.text import plain_text
from teachbot.tui.backend import EPS_THRESHOLD


class DecisionScreen(Screen[None]):
    """Runs ``TeachingSession.decide`` in a worker and shows its outcome."""

    AUTO_FOCUS = ""  # keys go to the screen's bindings until the teacher tabs
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("enter", "continue", "place objects"),
        Binding("b", "back", "back to the answers"),
        Binding("question_mark", "help", "help"),
        Binding("q", "app.quit", "quit"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.decision: Any = None
        self._failed = False

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="decision"):
            yield Static("", id="eps-line")
            with Horizontal(classes="gauge-row"):
                yield Label("ε_NN", classes="gauge-label")
                yield ProgressBar(total=100, show_eta=False, id="eps-gauge")
            with Horizontal(classes="gauge-row"):
                yield Label("ε*", classes="gauge-label")
                yield ProgressBar(total=100, show_eta=False, id="threshold-gauge")
            yield Static("", id="eps-threshold")
            yield Static("Deciding…", id="decision-status")
            yield ProgressBar(total=None, show_eta=False, id="training-bar")
            yield Static("", id="decision-outcome")
        yield Footer()

    def on_mount(self) -> None:
        session = self.app.session
        counts = session.counts
        answered = counts["yes"] + counts["no"]
        eps = "—" if session.eps_nn is None else f"{session.eps_nn:.0%}"
        skipped = f", {counts['skipped']} skipped" if counts["skipped"] else ""
        self.query_one("#eps-line", Static).update(
            f"[b]ε_NN = {eps}[/b]   {counts['yes']} of {answered} neighbours show"
            f" '{plain_text(session.relation)}'{skipped}"
        )
        self.query_one("#eps-gauge", ProgressBar).update(
            progress=round(100 * (session.eps_nn or 0))
        )
        self.query_one("#threshold-gauge", ProgressBar).update(progress=round(100 * EPS_THRESHOLD))
        self.query_one("#eps-threshold", Static).update(
            f"threshold ε* = {EPS_THRESHOLD:.0%}: at or above it the robot's prior metric is kept,"
            " below it a local metric is learned from your answers"
        )
        self.app.run_blocking(
            lambda: session.decide(progress=self._progress_from_thread),
            self.show_decision,
            name="decide",
            failed=self._show_failure,
        )

    def _show_failure(self, exc: BaseException) -> None:
        self._failed = True
        self.query_one("#decision-status", Static).update(
            "[red]The decision failed; press b to go back to the answers.[/]"
        )

    def _progress_from_thread(self, message: str) -> None:
        self.app.call_from_thread(self._show_progress, message)

    def _show_progress(self, message: str) -> None:
        self.query_one("#decision-status", Static).update(f"{message}…")

    def show_decision(self, decision: Any) -> None:
        """Show whether the prior metric is kept or which local metric was learned."""
        self.decision = decision
        self.query_one("#training-bar", ProgressBar).display = False
        status = self.query_one("#decision-status", Static)
        outcome = self.query_one("#decision-outcome", Static)
        if decision.use_prior:
            status.update("[b green]Prior metric kept[/]: ε_NN reaches the threshold.")
            outcome.update(
                "The robot already relates these scenes well; it will place new objects with "
                "the metric it knew.\n\n[b]enter[/b] place two new objects"
            )
        else:
            status.update("[b yellow]Local metric learned[/]: ε_NN is below the threshold.")
            outcome.update(
                "From the demos and your answers the robot learned a metric for this relation"
                f" ({self.app.backend.metric_display_name(decision.metric.name)}).\n\n"
                "[b]enter[/b] place two new objects"
            )

    def action_continue(self) -> None:
        if self.decision is None:
            self.notify("Still deciding…")
            return
        self.app.show_placement()

    def action_back(self) -> None:
        if self.decision is None and not self._failed:
            self.notify("Still deciding…")
            return
        # Changing an answer there reopens the decision (TeachingSession does that).
        self.app.show_queries()

    def action_help(self) -> None:
        from teachbot.tui.screens.help import HelpScreen

        self.app.push_screen(HelpScreen())
