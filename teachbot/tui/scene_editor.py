"""`teachbot scene new`: place an object by a reference with keys and save the scene file.

The picture (and the 3-D view when there is one) follows every key; the text says the
object's tilt and how it touches the reference.  The moves themselves are
`teachbot.scene_draft.SceneDraft`'s; this app only forwards keys and shows the result.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

from textual.app import App, ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.widgets import Footer, Header, Static

from teachbot.errors import InputError
from teachbot.scene import save_scene
from teachbot.scene_draft import SceneDraft
from teachbot.tui import pictures  # noqa: F401  (asks the terminal before Textual starts)
from teachbot.tui.records import summarize_scene
from teachbot.tui.widgets import FitLabel, SceneCard
from teachbot.viewer.picture import PictureCache

KEYS_TEXT = "←→↑↓ move  +/- up/down  d drop  t turn  o tip over  [ ] step  s save  q quit"


class SceneEditorApp(App[None]):
    """Move the object with keys; ``s`` saves the scene to ``out``."""

    CSS = """
    #editor { height: 1fr; padding: 0 1; }
    #editor-card { height: 1fr; }
    #editor-status { height: auto; }
    """
    TITLE = "teachbot scene new"
    ENABLE_COMMAND_PALETTE = False
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("left", "move(-1, 0, 0)", "←", show=False),
        Binding("right", "move(1, 0, 0)", "→", show=False),
        Binding("up", "move(0, 1, 0)", "↑", show=False),
        Binding("down", "move(0, -1, 0)", "↓", show=False),
        Binding("plus,equals_sign,pageup", "move(0, 0, 1)", "raise", show=False),
        Binding("minus,pagedown", "move(0, 0, -1)", "lower", show=False),
        Binding("d", "drop", "drop"),
        Binding("t", "turn(1)", "turn"),
        Binding("T", "turn(-1)", "turn back", show=False),
        Binding("o", "tip(1)", "tip over"),
        Binding("O", "tip(-1)", "tip back", show=False),
        Binding("right_square_bracket", "step(1)", "bigger step", show=False),
        Binding("left_square_bracket", "step(-1)", "smaller step", show=False),
        Binding("s", "save", "save"),
        Binding("q", "quit_editor", "quit"),
    ]

    def __init__(self, draft: SceneDraft, out: Path, viewer: Any, force: bool = False) -> None:
        super().__init__()
        self.draft = draft
        self.out = Path(out)
        self.viewer = viewer
        self.force = force
        self.pictures = PictureCache(capacity=16)
        self.saved = False
        self._warned_quit = False

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="editor"):
            yield FitLabel("", id="editor-title", style="bold")
            yield SceneCard("scene", id="editor-card")
            yield FitLabel(KEYS_TEXT, id="editor-keys")
            yield Static("", id="editor-status")
        yield Footer()

    def on_mount(self) -> None:
        draft = self.draft
        relation = f"'{draft.relation}'" if draft.relation else "a scene"
        self.query_one("#editor-title", FitLabel).set_text(
            f"Make {relation}: the {Path(draft.object).name.removeprefix('builtin:')} by the"
            f" {Path(draft.reference).name.removeprefix('builtin:')} → {self.out}"
        )
        self.refresh_scene("Move the object with the keys below; s saves.")

    def refresh_scene(self, status: str | None = None) -> None:
        """Show the draft: picture, words, pose; and send it to the 3-D view."""
        draft = self.draft
        scene = draft.scene()
        summary = summarize_scene(scene)
        x, y, z = draft.pose.translation
        self.query_one("#editor-card", SceneCard).show(
            summary, f"x {x:+.3f}  y {y:+.3f}  z {z:+.3f} m · step {draft.step * 100:g} cm"
        )
        if status is not None:
            self.query_one("#editor-status", Static).update(status)
        if getattr(self.viewer, "available", False):
            self.run_worker(
                lambda: self.viewer.show_scene(scene, "new scene"),
                group="viewer",
                thread=True,
                exit_on_error=False,
            )

    def action_move(self, dx: int, dy: int, dz: int) -> None:
        self.draft.move(dx, dy, dz)
        self.refresh_scene("")

    def action_turn(self, sign: int) -> None:
        self.draft.turn(sign)
        self.refresh_scene("")

    def action_tip(self, sign: int) -> None:
        self.draft.tip(sign)
        self.refresh_scene("")

    def action_step(self, sign: int) -> None:
        self.draft.change_step(sign)
        self.refresh_scene("")

    def action_drop(self) -> None:
        try:
            self.draft.drop()
        except InputError as exc:
            self.refresh_scene(f"[red]{exc}[/]")
            return
        self.refresh_scene("Dropped straight down onto what is below it.")

    def action_save(self) -> None:
        if self.out.exists() and not self.force and not self.saved:
            self.query_one("#editor-status", Static).update(
                f"[red]{self.out} exists[/]: run again with --force to replace it."
            )
            return
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            save_scene(self.draft.scene(), self.out)
        except OSError as exc:
            self.query_one("#editor-status", Static).update(f"[red]not saved: {exc}[/]")
            return
        self.saved = True
        self.query_one("#editor-status", Static).update(
            f"Saved {self.out}.  Use it with teachbot teach --demos {self.out}"
        )

    def action_quit_editor(self) -> None:
        if not self.saved and not self._warned_quit:
            self._warned_quit = True
            self.query_one("#editor-status", Static).update(
                "Not saved yet: s saves, q again quits without saving."
            )
            return
        self.exit()
