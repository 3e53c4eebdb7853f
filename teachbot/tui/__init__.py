"""The Textual teaching app behind ``teachbot teach`` (screens, widgets, no maths).

The app's names load on first use: commands that only format records for the terminal
(``teachbot sessions list``) import `teachbot.tui.records` without starting Textual.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TeachApp", "TeachBackend", "TeachOptions"]


def __getattr__(name: str) -> Any:
    if name in ("TeachApp", "TeachOptions"):
        from teachbot.tui import app

        return getattr(app, name)
    if name == "TeachBackend":
        from teachbot.tui.backend import TeachBackend

        return TeachBackend
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
