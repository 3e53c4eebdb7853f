"""Text that came from a person or a file, made safe to show in a terminal.

Names of teachers, relations, scenes and models are stored as given and may hold anything:
Rich / Textual markup (``[/]`` crashes a renderer, ``[@click=...]`` is an action), ANSI
escape sequences (clear the screen, set the window title), other control characters, or
megabytes of text.  `plain_text` turns such a string into one short line that every
renderer shows literally; `clean_text` does the same for places that print without markup.
"""

from __future__ import annotations

import re
import unicodedata

DEFAULT_LIMIT = 200
ELLIPSIS = "…"
# ESC-introduced sequences: CSI (ESC [ ... final), OSC (ESC ] ... BEL or ST), and any other
# two-character escape; their C1 single-byte forms are removed as control characters below.
_ESCAPES = re.compile(
    r"\x1b\[[0-?]*[ -/]*[@-~]?"
    r"|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?"
    r"|\x1b[PX^_][^\x1b]*(?:\x1b\\)?"
    r"|\x1b.?",
    re.DOTALL,
)
_WHITESPACE = re.compile(r"[\t\n\r\v\f\x85\u2028\u2029]+")
# Unicode format characters that reorder or hide text (bidi overrides and isolates, BOM,
# zero-width joiners are harmless but invisible; bidi ones can disguise a name).
_BIDI = re.compile("[\u200e\u200f\u202a-\u202e\u2066-\u2069\ufeff]")
_BRACKET = re.compile(r"\\*\[|\\+$")


def clean_text(value: object, limit: int = DEFAULT_LIMIT) -> str:
    """``value`` as one printable line of at most ``limit`` characters.

    Escape sequences, control and bidi-override characters are removed, line breaks and
    tabs become spaces, and a longer text is cut to ``limit`` characters ending in ``…``.
    Markup is *not* escaped: use `plain_text` where Rich or Textual will render the string.

    Parameters
    ----------
    value : object
        Any value; ``None`` gives ``""``, other non-strings their ``str()``.
    limit : int
        Maximum length of the result (at least 1).

    Returns
    -------
    str
    """
    if value is None:
        return ""
    text = value if isinstance(value, str) else str(value)
    limit = max(1, int(limit))
    # Work on a bounded prefix: a 5 MB name must not cost more than a short one.
    text = text[: 8 * limit + 64]
    text = _ESCAPES.sub("", text)
    text = _WHITESPACE.sub(" ", text)
    text = _BIDI.sub("", text)
    text = "".join(ch for ch in text if unicodedata.category(ch) not in ("Cc", "Cs", "Co"))
    if len(text) > limit:
        text = text[: limit - 1] + ELLIPSIS
    return text


def escape_markup(text: str) -> str:
    """``text`` with every ``[`` escaped, so Rich and Textual markup show it literally.

    A backslash right before ``[`` (or at the end, where the caller's next tag may follow)
    would itself be read as an escape, so it is shown as the look-alike U+29F5.
    """

    def replace(match: re.Match[str]) -> str:
        found = match.group()
        if found.endswith("["):
            return "⧵" * (len(found) - 1) + "\\["
        return "⧵" * len(found)

    return _BRACKET.sub(replace, text)


def plain_text(value: object, limit: int = DEFAULT_LIMIT) -> str:
    """`clean_text` with markup escaped: safe inside Rich / Textual markup strings.

    Parameters
    ----------
    value : object
        A name or other text that came from a person or a file.
    limit : int
        Maximum number of characters shown (the escaping may add backslashes).

    Returns
    -------
    str
        One line that renders exactly as the (cleaned, shortened) text.

    Examples
    --------
    >>> plain_text("[/]bold\\x1b[2J")
    '\\\\[/]bold'
    """
    return escape_markup(clean_text(value, limit))
