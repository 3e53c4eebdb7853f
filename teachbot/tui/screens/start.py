"""Start screen: the database, the demonstrations, the relation's and teacher's names."""

from __future__ import annotations

from typing import Any, ClassVar

from rich.markup import escape
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Input, Label, OptionList, Static
from textual.widgets.option_list import Option

from teachbot.errors import InputError
from teachbot.scene import Scene
from teachbot.tui.records import middle_ellipsis
from teachbot.tui.widgets import FitLabel


class StartScreen(Screen[None]):
    """Pick or load demos, name the relation and the teacher, or resume / review."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("r", "resume", "resume"),
        Binding("v", "review", "past sessions"),
        Binding("question_mark", "help", "help"),
        Binding("escape", "focus_demos", "demos", show=False),
        # Not a priority binding: in the name fields q is a letter (ctrl+q quits there).
        Binding("q", "app.quit", "quit"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self._demo_sets: list[Any] = []
        self._demos: list[Scene] = []
        self._unfinished: list[Any] = []

    def compose(self) -> ComposeResult:
        app = self.app
        yield Header()
        with Vertical(id="start"):
            for line in app.backend.database_lines():
                yield FitLabel(line, classes="info-line")
            yield FitLabel(app.viewer_line(), classes="info-line", id="viewer-line")
            yield FitLabel("", id="resume-offer")
            yield Label("[b]Demonstrations[/b] — pick a built-in set (enter) or load files below")
            yield OptionList(id="demo-sets", compact=True)
            with Horizontal(classes="field-row"):
                yield Label("scene files", classes="field-label")
                yield Input(
                    placeholder="A.json B.json or a folder, then enter",
                    id="demo-files",
                    compact=True,
                )
            with Horizontal(classes="field-row"):
                yield Label("relation", classes="field-label")
                yield Input(placeholder="name of the new relation", id="relation", compact=True)
            with Horizontal(classes="field-row"):
                yield Label("teacher", classes="field-label")
                yield Input(placeholder="your name", id="teacher", compact=True)
            yield Static("", id="start-status")
        yield Footer()

    def on_mount(self) -> None:
        app = self.app
        demo_list = self.query_one("#demo-sets", OptionList)
        demo_list.add_option(Option("loading the built-in demo sets…", disabled=True))
        self.query_one("#relation", Input).value = app.options.relation or ""
        teacher = app.options.teacher or app.backend.default_teacher()
        self.query_one("#teacher", Input).value = teacher
        self.refresh_resume_offer()
        demo_list.focus()
        self._set_status(
            "Pick demos, name the relation, enter on the teacher starts.  [dim]q quits[/]"
        )
        app.run_blocking(
            app.backend.demo_sets,
            self.show_demo_sets,
            name="demo-sets",
            failed=lambda exc: self.show_demo_sets([]),
        )

    def show_demo_sets(self, demo_sets: list[Any]) -> None:
        """Fill the list of built-in demo sets (loaded in a worker)."""
        if not self.is_attached:  # the teacher already moved on (loaded files, resumed)
            return
        self._demo_sets = list(demo_sets)
        demo_list = self.query_one("#demo-sets", OptionList)
        demo_list.clear_options()
        for demo_set in self._demo_sets:
            demo_list.add_option(Option(demo_set.title))
        if not self._demo_sets:
            demo_list.add_option(Option("no built-in demo sets: load scene files", disabled=True))
        else:
            demo_list.highlighted = 0

    def on_screen_resume(self) -> None:
        self.refresh_resume_offer()

    def refresh_resume_offer(self) -> None:
        """Offer the newest unfinished session, if there is one."""
        self._unfinished = self.app.backend.unfinished_sessions()
        offer = self.query_one("#resume-offer", FitLabel)
        if self._unfinished:
            row = self._unfinished[0]
            relation = middle_ellipsis(row.relation, 24)
            offer.set_text(
                f"Unfinished: session {row.id} '{relation}' ({row.answered} of {row.queries}"
                " answered) — r resumes",
                style="bold",
            )
            offer.display = True
        else:
            offer.display = False

    def _set_status(self, text: str) -> None:
        self.query_one("#start-status", Static).update(text)

    # ------------------------------------------------------------------ events

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        if event.option_index >= len(self._demo_sets):
            return
        demo_set = self._demo_sets[event.option_index]
        self._demos = list(demo_set.scenes)
        self.query_one("#relation", Input).value = demo_set.relation
        self._set_status(f"{len(self._demos)} demos of '{demo_set.relation}' chosen.")
        self.query_one("#relation", Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "demo-files":
            try:
                self._demos = self.app.backend.load_scene_files(event.value)
            except InputError as exc:
                self._set_status(f"[red]{exc}[/]")
                return
            relation = self.app.backend.default_relation_name(self._demos)
            if relation != "new relation" or not self.query_one("#relation", Input).value:
                self.query_one("#relation", Input).value = relation
            loaded = f"Loaded {len(self._demos)} scene(s) from {escape(event.value)}."
            self._set_status(loaded)
            self.query_one("#relation", Input).focus()
            demos = self._demos
            self.app.run_blocking(
                lambda: self.app.backend.demo_warning(demos),
                lambda warning: self._warn(demos, warning, loaded),
                name="demo-check",
            )
        elif event.input.id == "relation":
            self.query_one("#teacher", Input).focus()
        elif event.input.id == "teacher":
            self.start()

    def _warn(self, demos: list[Scene], warning: str | None, loaded: str) -> None:
        if warning is None or demos is not self._demos or not self.is_attached:
            return
        self._set_status(f"{loaded}  [yellow]{escape(warning)}[/]")
        self.notify(warning, title="demos", severity="warning", timeout=8)

    def start(self) -> None:
        """Start the session with the chosen demos and names."""
        relation = self.query_one("#relation", Input).value.strip()
        teacher = self.query_one("#teacher", Input).value.strip()
        if not self._demos:
            self._set_status("[red]Choose a demo set or load scene files first.[/]")
            self.query_one("#demo-sets", OptionList).focus()
            return
        if not relation:
            self._set_status("[red]Name the relation you are teaching.[/]")
            self.query_one("#relation", Input).focus()
            return
        if not teacher:
            self._set_status("[red]Type your name.[/]")
            return
        self._set_status(f"Starting '{relation}' with {len(self._demos)} demos…")
        self.app.begin_session(self._demos, relation, teacher)

    # ------------------------------------------------------------------ actions

    def action_resume(self) -> None:
        if not self._unfinished:
            self._set_status("No unfinished session to resume.")
            return
        self.app.resume_session(self._unfinished[0].id)

    def action_review(self) -> None:
        from teachbot.tui.screens.review import ReviewScreen

        self.app.push_screen(ReviewScreen())

    def action_help(self) -> None:
        from teachbot.tui.screens.help import HelpScreen

        self.app.push_screen(HelpScreen())

    def action_focus_demos(self) -> None:
        self.query_one("#demo-sets", OptionList).focus()
