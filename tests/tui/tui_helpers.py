"""Helpers for driving the teaching app in tests."""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable, Coroutine
from typing import Any


async def settle(pilot) -> None:
    """Wait until no worker runs and the screen has caught up with their results."""
    for _ in range(200):
        await pilot.pause()
        if not any(worker.is_running for worker in pilot.app.workers):
            await pilot.pause()
            if not any(worker.is_running for worker in pilot.app.workers):
                return
        await pilot.app.workers.wait_for_complete()
    raise AssertionError("workers did not finish")


def run_async(test: Callable[..., Coroutine[Any, Any, None]]) -> Callable[..., None]:
    """Run an async test function to completion (no pytest asyncio plugin needed)."""

    @functools.wraps(test)
    def wrapper(*args: Any, **kwargs: Any) -> None:
        asyncio.run(test(*args, **kwargs))

    return wrapper


async def press(pilot, *keys: str) -> None:
    """Press keys one by one, letting workers finish after each."""
    for key in keys:
        await pilot.press(key)
        await settle(pilot)


def assert_nothing_cut(screen) -> None:
    """Every one-line text fits its width (long names are shortened with … instead), and so
    does every line of a `FitLines`."""
    from rich.cells import cell_len
    from textual.widgets import Label, Static

    from teachbot.tui.widgets import FitLabel, FitLines

    for widget in screen.query(Static).results():
        if not widget.display or widget.region.width == 0:
            continue
        if widget.region.height != 1 and not isinstance(widget, Label | FitLabel | FitLines):
            continue  # several lines: wrapping is its layout
        width = widget.content_size.width
        for line in str(widget.render()).splitlines():
            assert cell_len(line) <= width, f"cut: {line!r} in {width} columns ({widget})"
