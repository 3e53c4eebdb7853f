"""A scene's picture inside the terminal (textual-image), drawn in a worker and cached.

textual-image picks the terminal's best graphics: the Kitty graphics protocol or Sixel where
the terminal answers for them, coloured unicode half blocks everywhere else (tmux, plain
SSH).  ``TEACHBOT_PICTURES=blocks`` forces half blocks, ``off`` shows no pictures.

Importing this module queries the terminal (textual-image does, once): import it before the
Textual app starts, as `teachbot teach` does.
"""

from __future__ import annotations

import os
from typing import Any

import textual_image.renderable
import textual_image.widget  # queries the terminal now: it cannot once Textual runs
from textual.containers import Container
from textual.widgets import Static

from teachbot.scene import Scene
from teachbot.viewer.picture import PictureCache

PICTURES_ENV = "TEACHBOT_PICTURES"
MODES = ("auto", "blocks", "off")
_CELL_FALLBACK = (10, 20)
_shared_cache = PictureCache()


def picture_mode() -> str:
    """``auto``, ``blocks`` or ``off`` (from ``TEACHBOT_PICTURES``; unknown values: auto)."""
    mode = os.environ.get(PICTURES_ENV, "auto").strip().lower()
    return mode if mode in MODES else "auto"


def _image_class() -> type:
    """The textual-image widget: Kitty / Sixel when the terminal has it, else half blocks."""
    detected = textual_image.renderable.Image
    graphics = (textual_image.renderable.SixelImage, textual_image.renderable.TGPImage)
    if picture_mode() == "auto" and detected in graphics:
        return textual_image.widget.Image
    return textual_image.widget.HalfcellImage


def _cell_pixels() -> tuple[int, int]:
    try:
        cell = textual_image.widget.get_cell_size()
        return int(cell.width), int(cell.height)
    except Exception:  # no terminal to ask: the VT340 sizes textual-image assumes too
        return _CELL_FALLBACK


class ScenePicture(Container):
    """The picture of one scene, fitted to the widget; drawn off the event loop.

    ``show(scene)`` returns at once: a cached picture appears straight away, otherwise a
    thread worker draws it (``drawing…`` meanwhile) and a newer ``show`` wins over it.
    """

    DEFAULT_CSS = """
    ScenePicture { width: 1fr; height: 1fr; min-height: 3; }
    ScenePicture > .picture { width: 1fr; height: 1fr; }
    ScenePicture > .picture-note { width: 1fr; height: 1fr; color: $text-muted; }
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._scene: Scene | None = None
        self._wanted: tuple[int, int, int] | None = None  # (scene identity, width, height)
        self.shown: Any = None  # the PIL image on screen, None while there is none

    def compose(self):
        yield Static("", classes="picture-note")
        if picture_mode() != "off":
            yield _image_class()(classes="picture")

    def on_mount(self) -> None:
        self._show_image(None, "")

    @property
    def cache(self) -> PictureCache:
        return getattr(self.app, "pictures", None) or _shared_cache

    def show(self, scene: Scene | None) -> None:
        """Show ``scene``'s picture (``None`` clears it)."""
        self._scene = scene
        self._request()

    def on_resize(self) -> None:
        self._request()

    def _pixels(self) -> tuple[int, int] | None:
        cols, rows = self.content_size.width, self.content_size.height
        if cols <= 0 or rows <= 0:
            return None
        # Whole pairs of cells, so that a one-cell change of size does not redraw.
        cols, rows = max(2, cols - cols % 2), max(2, rows - rows % 2)
        cell_w, cell_h = _cell_pixels()
        return min(cols * cell_w, 4000), min(rows * cell_h, 4000)

    def _request(self) -> None:
        if not self.is_mounted:
            return
        scene = self._scene
        if scene is None:
            self._wanted = None
            self._show_image(None, "")
            return
        if picture_mode() == "off":
            self._show_image(None, "(pictures are off: TEACHBOT_PICTURES=off)")
            return
        pixels = self._pixels()
        if pixels is None:
            return
        wanted = (id(scene), *pixels)
        if wanted == self._wanted and self.shown is not None:
            return
        self._wanted = wanted
        cached = self.cache.get(scene, *pixels)
        if cached is not None:
            self._show_image(cached, "")
            return
        self._show_image(None, "drawing…")
        cache, app = self.cache, self.app

        def draw() -> None:
            try:
                picture = cache.picture(scene, *pixels)
            except Exception as exc:  # a broken mesh must not stop the teaching
                self._deliver(app, wanted, None, f"no picture ({type(exc).__name__}: {exc})")
                return
            self._deliver(app, wanted, picture, "")

        app.run_worker(draw, name="picture", group="pictures", thread=True, exit_on_error=False)

    def _deliver(self, app: Any, wanted: tuple, picture: Any, note: str) -> None:
        if not app.is_running:
            return
        try:
            app.call_from_thread(self._arrived, wanted, picture, note)
        except RuntimeError:  # the app stopped meanwhile
            pass

    def _arrived(self, wanted: tuple, picture: Any, note: str) -> None:
        if wanted == self._wanted and self.is_mounted:
            self._show_image(picture, note)

    def _show_image(self, picture: Any, note: str) -> None:
        self.shown = picture
        note_widget = self.query_one(".picture-note", Static)
        note_widget.update(note)
        images = self.query(".picture")
        for image in images:
            image.image = picture
            image.display = picture is not None
        note_widget.display = picture is None
