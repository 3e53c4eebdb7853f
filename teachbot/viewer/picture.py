"""Pictures of scenes without a display: for the terminal (`teachbot teach`) and PNG files.

The drawing is the matplotlib renderer of `teachbot dataset preview`
(`teachbot.datasets.preview.draw_scene`: reference blue, object red, a grey table plane),
rendered off screen with the Agg canvas (no pyplot, so it is safe in worker threads).
`PictureCache` keeps each scene's picture once per size, keyed by the scene's content (its
models and poses), so a scene shown again is not drawn again.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path

from PIL import Image

from teachbot.scene import Scene

DPI = 80
DEFAULT_SIZE = (320, 240)  # pixels; the terminal widget scales it to its cells
MAX_PIXELS = 4000  # bound on either side of a picture (numeric inputs are bounded)
CAPTION_HEIGHT = 28


def _check_size(width: int, height: int) -> tuple[int, int]:
    from teachbot.errors import InputError

    width, height = int(width), int(height)
    if not (16 <= width <= MAX_PIXELS and 16 <= height <= MAX_PIXELS):
        raise InputError(f"a picture is 16 to {MAX_PIXELS} pixels a side, got {width}×{height}")
    return width, height


def render_scene(
    scene: Scene, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]
) -> Image.Image:
    """Draw ``scene`` into an RGB picture of ``width`` × ``height`` pixels.

    Parameters
    ----------
    scene : Scene
        Its models are loaded (cached) to draw their meshes.
    width, height : int
        Pixels (16 to 4000 each).

    Returns
    -------
    PIL.Image.Image
        RGB; the reference object blue, the moving object red, on white.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from teachbot.datasets.preview import draw_scene

    width, height = _check_size(width, height)
    figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI, facecolor="white")
    canvas = FigureCanvasAgg(figure)
    ax = figure.add_axes((0, 0, 1, 1), projection="3d")
    draw_scene(ax, scene)
    # Fill the frame: matplotlib's 3-D axes leave a wide margin around the box.
    ax.set_box_aspect((1, 1, 1), zoom=1.35)
    canvas.draw()
    image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba())
    return image.convert("RGB")


def sheet(
    pictures: Sequence[Image.Image],
    captions: Sequence[str] | None = None,
    columns: int | None = None,
) -> Image.Image:
    """Pictures in rows of ``columns`` (default: all in one row), each captioned underneath."""
    from PIL import ImageDraw

    if not pictures:
        raise ValueError("no pictures to put on a sheet")
    captions = list(captions or [])
    columns = max(1, min(columns or len(pictures), len(pictures)))
    rows = -(-len(pictures) // columns)
    extra = CAPTION_HEIGHT if captions else 0
    cell_w = max(p.width for p in pictures)
    cell_h = max(p.height for p in pictures) + extra
    page = Image.new("RGB", (cell_w * columns, cell_h * rows), "white")
    draw = ImageDraw.Draw(page)
    for index, picture in enumerate(pictures):
        x, y = (index % columns) * cell_w, (index // columns) * cell_h
        page.paste(picture, (x, y))
        if index < len(captions):
            draw.text((x + 6, y + cell_h - extra + 6), captions[index], fill=(34, 34, 34))
    return page


def write_png(
    scenes: Sequence[Scene],
    path: str | Path,
    captions: Sequence[str] | None = None,
    size: tuple[int, int] = (480, 360),
    columns: int | None = None,
) -> Path:
    """Draw ``scenes`` (captioned, ``columns`` a row) into the PNG file ``path``; returns it."""
    pictures = [render_scene(scene, *size) for scene in scenes]
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet(pictures, captions, columns).save(out, format="PNG")
    return out


def picture_key(scene: Scene) -> str:
    """What a picture depends on: the scene's models and poses (not its name)."""
    from teachbot.store.database import scene_content_hash

    return scene_content_hash(scene)


class PictureCache:
    """Rendered pictures by (scene content, size), the least recently used dropped first.

    Thread-safe: workers draw (one at a time), the event loop reads.
    """

    def __init__(self, capacity: int = 64) -> None:
        self.capacity = int(capacity)
        self._pictures: OrderedDict[tuple[str, int, int], Image.Image] = OrderedDict()
        self._lock = threading.Lock()
        self._drawing = threading.Lock()  # one drawing at a time: matplotlib shares caches
        self.renders = 0  # pictures drawn so far (what the cache saved is visible in tests)

    def get(self, scene: Scene, width: int, height: int) -> Image.Image | None:
        """The cached picture, or ``None`` when it was not drawn yet."""
        key = (picture_key(scene), int(width), int(height))
        with self._lock:
            picture = self._pictures.get(key)
            if picture is not None:
                self._pictures.move_to_end(key)
            return picture

    def picture(self, scene: Scene, width: int, height: int) -> Image.Image:
        """The picture of ``scene`` at this size, drawn on the first request (slow: a worker)."""
        cached = self.get(scene, width, height)
        if cached is not None:
            return cached
        with self._drawing:
            cached = self.get(scene, width, height)
            if cached is not None:
                return cached
            picture = render_scene(scene, width, height)
            key = (picture_key(scene), int(width), int(height))
            with self._lock:
                self.renders += 1
                self._pictures[key] = picture
                while len(self._pictures) > self.capacity:
                    self._pictures.popitem(last=False)
        return picture
