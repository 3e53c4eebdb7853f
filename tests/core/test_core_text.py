"""Text from people and files is shown as text: no markup, no escapes, bounded length."""

from __future__ import annotations

import time

import pytest
from rich.text import Text
from textual.content import Content

from teachbot.text import clean_text, plain_text

NASTY = [
    "[/]",
    "[b]bold[/b]",
    "[@click=app.quit]quit[/]",
    "[$accent]var",
    "[red]open",
    "\\[/]",
    "ends in \\",
    "[1, 2]",
]


@pytest.mark.parametrize("name", NASTY)
def test_markup_is_shown_literally_by_rich_and_textual(name):
    escaped = plain_text(name)
    # A backslash before "[" or at the end would escape the next tag: it shows as "⧵".
    expected = name.replace("\\", "⧵")
    for render in (Text.from_markup, Content.from_markup):
        assert render(f"[b]{escaped}[/b]").plain == expected


@pytest.mark.parametrize(
    ("raw", "shown"),
    [
        ("a\x1b[2Jb", "ab"),  # clear screen
        ("\x1b]0;window title\x07name", "name"),  # OSC: set the title
        ("x\x1b]8;;http://e.vil\x1b\\link", "xlink"),  # OSC 8 hyperlink with ST
        ("bell\x07", "bell"),
        ("\x9b31mred", "31mred"),  # C1 CSI is a control character
        ("two\nlines\tand tab", "two lines and tab"),
        ("right\u202eto left", "rightto left"),
        ("nul\x00", "nul"),
    ],
)
def test_control_characters_and_escapes_are_removed(raw, shown):
    assert clean_text(raw) == shown
    assert plain_text(raw) == shown


def test_length_is_bounded_and_fast():
    started = time.perf_counter()
    shown = plain_text("A" * 5_000_000, limit=50)
    assert time.perf_counter() - started < 0.5
    assert len(shown) == 50 and shown.endswith("…")
    assert clean_text("short", limit=50) == "short"


def test_non_strings():
    assert plain_text(None) == ""
    assert plain_text(12) == "12"
