"""Captions as PNG images (meshcat 0.3.2 draws text only as a texture)."""

from __future__ import annotations

import importlib.util
import io
from functools import lru_cache
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

FONT_PIXELS = 64
PAD_X, PAD_Y = 28, 14
TEXT_COLOUR = (34, 34, 34)
PANEL_COLOUR = (255, 255, 255)
BORDER_COLOUR = (150, 150, 150)


@lru_cache(maxsize=1)
def _font() -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    # matplotlib ships DejaVu; find its file without importing matplotlib (slow).
    spec = importlib.util.find_spec("matplotlib")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        path = Path(folder) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans-Bold.ttf"
        try:
            return ImageFont.truetype(str(path), FONT_PIXELS)
        except OSError:
            continue
    return ImageFont.load_default(size=FONT_PIXELS)


@lru_cache(maxsize=512)
def caption_png(text: str) -> tuple[bytes, float]:
    """A caption drawn as dark text on a white panel with a grey border.

    Returns
    -------
    png : bytes
        The image, encoded as PNG.
    aspect : float
        Its width divided by its height (the plane it is shown on keeps this ratio).
    """
    font = _font()
    left, _, right, _ = font.getbbox(text or " ")
    ascent, descent = font.getmetrics()
    width = max(right - left, 1) + 2 * PAD_X
    height = ascent + descent + 2 * PAD_Y
    # Opaque all over: a transparent texture would need depth sorting in the browser.
    image = Image.new("RGB", (width, height), PANEL_COLOUR)
    draw = ImageDraw.Draw(image)
    draw.rectangle((0, 0, width - 1, height - 1), outline=BORDER_COLOUR, width=4)
    draw.text((PAD_X - left, PAD_Y), text, font=font, fill=TEXT_COLOUR)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", optimize=False, compress_level=3)
    return buffer.getvalue(), width / height
