"""The Textual teaching app behind ``teachbot teach`` (screens, widgets, no maths)."""

from teachbot.tui.app import TeachApp, TeachOptions
from teachbot.tui.backend import TeachBackend

__all__ = ["TeachApp", "TeachBackend", "TeachOptions"]
