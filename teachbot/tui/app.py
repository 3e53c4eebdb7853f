"""The teaching app: a Textual `App` that walks a teacher through one session.

The app holds the store-facing `TeachBackend`, the viewer and the current
`TeachingSession`; screens read state from them and forward keys.  Anything that may
take longer than a key press (starting a session, training, pose search, viewer calls)
runs in a thread worker and reports back with ``call_from_thread``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from textual.app import App
from textual.binding import Binding, BindingType
from textual.worker import Worker

from teachbot.errors import InputError
from teachbot.imitation import SearchOptions
from teachbot.scene import Scene
from teachbot.tui import pictures  # noqa: F401  (asks the terminal before Textual starts)
from teachbot.tui.backend import TeachBackend
from teachbot.tui.records import middle_ellipsis
from teachbot.viewer.picture import PictureCache

T = TypeVar("T")
SUB_TITLE_WIDTH = 44  # what the header has left at 80 columns after the title and icons


@dataclass
class TeachOptions:
    """What `teachbot teach` was asked for on the command line.

    Attributes
    ----------
    demos : list of Scene or None
        Demonstrations given with ``--demos``; the app then opens on the first query.
    relation, teacher : str or None
        The new relation's name and the teacher's name, when given.
    resume : bool
        Resume the latest unfinished session straight away.
    review : bool
        Open on the review of past sessions.
    search_options : SearchOptions or None
        How the pose search places objects (``TeachingSession.imitate``); None: the
        paper's search.
    neighbours : int
        Nearest scenes asked about per demo (Q in the paper).
    """

    demos: list[Scene] | None = None
    relation: str | None = None
    teacher: str | None = None
    resume: bool = False
    review: bool = False
    search_options: SearchOptions | None = None
    neighbours: int = 8


class TeachApp(App[None]):
    """Teach a robot a new spatial relation: demos → queries → decision → placement → save."""

    CSS_PATH = "teachbot.tcss"
    TITLE = "teachbot teach"
    ENABLE_COMMAND_PALETTE = False
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("ctrl+q", "quit", "quit", priority=True, show=False)
    ]

    def __init__(
        self, backend: TeachBackend, viewer: Any, options: TeachOptions | None = None
    ) -> None:
        super().__init__()
        self.backend = backend
        self.viewer = viewer
        self.pictures = PictureCache()  # every scene's picture, drawn once per size
        self.options = options or TeachOptions()
        self.session: Any = None
        self._viewer_lock = threading.Lock()

    # ------------------------------------------------------------------ lifecycle

    def on_mount(self) -> None:
        from teachbot.tui.screens.review import ReviewScreen
        from teachbot.tui.screens.start import StartScreen

        # The 3-D view's address stays in the header on every screen (a resume skips the
        # start screen, which also shows it).
        url = getattr(self.viewer, "url", None)
        where = f"3-D view {url}" if url else self.backend.database_path_text()
        self.sub_title = middle_ellipsis(where, SUB_TITLE_WIDTH)
        # With --demos or --resume the session's own screen comes first (no start screen
        # underneath: it would be torn down while still mounting).
        if self.options.review:
            self.push_screen(StartScreen())
            self.push_screen(ReviewScreen())
        elif self.options.demos:
            self.begin_session(
                self.options.demos,
                self.options.relation or self.backend.default_relation_name(self.options.demos),
                self.options.teacher or self.backend.default_teacher(),
            )
        elif self.options.resume:
            unfinished = self.backend.unfinished_sessions()
            if unfinished:
                self.resume_session(unfinished[0].id)
            else:
                self.push_screen(StartScreen())
                self.notify("No unfinished session to resume.", severity="warning")
        else:
            self.push_screen(StartScreen())

    def resume_hint(self) -> str | None:
        """After quitting mid-session: how to continue it (printed on the terminal)."""
        session = self.session
        if session is None:
            return None
        try:
            state = session.state
        except Exception:  # the database is closed or the session deleted meanwhile
            return None
        if state == "finished":
            return None
        return (
            f"Session {session.id} '{session.relation}' is saved ({state});"
            " `teachbot teach --resume` continues it."
        )

    def viewer_line(self) -> str:
        """Where the 3-D view is, or why there is none."""
        url = getattr(self.viewer, "url", None)
        if url:
            return f"3-D view  {url}  (open it in a browser)"
        message = getattr(self.viewer, "message", None) or "off"
        return f"3-D view  {message}; scenes are summarised as text"

    # ------------------------------------------------------------------ sessions

    def begin_session(self, demos: list[Scene], relation: str, teacher: str) -> None:
        """Start a new teaching session in a worker, then show its first query."""
        self.run_blocking(
            lambda: self.backend.start_session(relation, teacher, demos, self.options.neighbours),
            self.enter_session,
            name="start-session",
            failed=self._fall_back_to_start,
        )

    def resume_session(self, session_id: int) -> None:
        """Load an unfinished session in a worker and continue where it stopped."""
        self.run_blocking(
            lambda: self.backend.resume_session(session_id),
            self.enter_session,
            name="resume",
            failed=self._fall_back_to_start,
        )

    def _fall_back_to_start(self, exc: BaseException) -> None:
        # With --demos or --resume nothing is on screen yet: offer the start screen.
        from teachbot.tui.screens.start import StartScreen

        if len(self.screen_stack) == 1:
            self.push_screen(StartScreen())

    def enter_session(self, session: Any) -> None:
        """Make ``session`` the current one and show the screen for its state."""
        self.session = session
        self.show_stage()
        # While the teacher answers: the shapes the placement screen's suggestion compares.
        self.run_blocking(self.backend.prepare_new_objects, name="library-shapes", group="warm")

    def show_stage(self) -> None:
        """Switch to the screen that matches the current session's state."""
        from teachbot.tui.screens.placement import PlacementScreen
        from teachbot.tui.screens.queries import QueriesScreen
        from teachbot.tui.screens.summary import SummaryScreen

        state = self.session.state
        if state == "asking":
            screen = QueriesScreen()
        elif state in ("decided", "placed"):
            screen = PlacementScreen()
        elif state == "scored":
            self.finish_session()
            return
        else:
            screen = SummaryScreen(None)
        self._switch(screen)

    def show_decision(self) -> None:
        """Go from the queries to the decision screen."""
        from teachbot.tui.screens.decision import DecisionScreen

        self._switch(DecisionScreen())

    def show_queries(self) -> None:
        """Back to the queries (answers can be changed until the placement is scored)."""
        from teachbot.tui.screens.queries import QueriesScreen

        self._switch(QueriesScreen())

    def show_placement(self) -> None:
        """Go from the decision to the placement screen."""
        from teachbot.tui.screens.placement import PlacementScreen

        self._switch(PlacementScreen())

    def finish_session(self) -> None:
        """Save the session (demos join the database) in a worker, then show the summary."""
        from teachbot.tui.screens.summary import SummaryScreen

        session = self.session
        self.run_blocking(
            lambda: self.backend.finish_session(session),
            lambda summary: self._switch(SummaryScreen(summary)),
            name="finish",
        )

    def new_session(self) -> None:
        """Back to the start screen for another relation."""
        from teachbot.tui.screens.start import StartScreen

        self.session = None
        self._switch(StartScreen())

    def _switch(self, screen: Any) -> None:
        # One screen above the default one at a time; stages replace each other.
        if len(self.screen_stack) > 1:
            self.switch_screen(screen)
        else:
            self.push_screen(screen)

    # ------------------------------------------------------------------ workers

    def run_blocking(
        self,
        work: Callable[[], T],
        done: Callable[[T], None] | None = None,
        *,
        name: str,
        group: str = "work",
        failed: Callable[[BaseException], None] | None = None,
    ) -> Worker[None]:
        """Run ``work`` in a thread worker; call ``done(result)`` back on the event loop.

        Errors are shown as a notification (an `InputError` as the user's mistake, anything
        else with its type), then ``failed(error)`` runs if given.
        """

        def runner() -> None:
            try:
                result = work()
            except Exception as exc:  # shown to the user; the app keeps running
                self._call_back(self._report_failure, exc, failed)
                return
            if done is not None:
                self._call_back(done, result)

        return self.run_worker(runner, name=name, group=group, thread=True, exit_on_error=False)

    def _call_back(self, callback: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        # The teacher may have quit while the work ran: then there is no loop to call back.
        if not self.is_running:
            return
        try:
            self.call_from_thread(callback, *args, **kwargs)
        except RuntimeError:
            pass

    def _report_failure(
        self, exc: BaseException, failed: Callable[[BaseException], None] | None
    ) -> None:
        text = str(exc) if isinstance(exc, InputError) else f"{type(exc).__name__}: {exc}"
        self.notify(text, title="error", severity="error", timeout=10)
        if failed is not None:
            failed(exc)

    def show_in_viewer(self, call: Callable[[Any], None]) -> None:
        """Run ``call(viewer)`` in a thread: viewer calls block on a network round trip."""

        def runner() -> None:
            with self._viewer_lock:  # one request at a time, in the order they were made
                before = getattr(self.viewer, "message", None)
                try:
                    call(self.viewer)
                except Exception as exc:  # a lost browser must not stop the teaching
                    self._call_back(self.notify, f"3-D view: {exc}", severity="warning")
                    return
                # Viewers degrade instead of raising; say so once when the view is lost.
                message = getattr(self.viewer, "message", None)
                if message and message != before:
                    self._call_back(self.notify, f"3-D view: {message}", severity="warning")

        self.run_worker(runner, name="viewer", group="viewer", thread=True, exit_on_error=False)
