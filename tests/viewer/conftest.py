"""Shared fixtures of the viewer tests: scenes, a live viewer, headless Chromium screenshots."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene
from teachbot.viewer import open_viewer
from tests.viewer.browser import HEADLESS_FLAGS

WINDOW = (1200, 700)


def find_chromium() -> str | None:
    for candidate in ("/usr/bin/chromium", "chromium", "chromium-browser"):
        path = shutil.which(candidate)
        if path:
            return path
    return None


@pytest.fixture(scope="session")
def chromium() -> str:
    path = find_chromium()
    if path is None:
        pytest.skip(
            "headless Chromium is not installed (.ci/run installs it: apt-get install chromium)"
        )
    return path


@pytest.fixture
def screenshot(chromium: str, tmp_path: Path) -> Callable[..., np.ndarray]:
    """``screenshot(url, budget_ms=...)`` -> (H, W, 3) uint8 array of the rendered page."""
    counter = iter(range(1_000))

    def take(url: str, budget_ms: int = 2500, name: str | None = None) -> np.ndarray:
        index = next(counter)
        out = tmp_path / (name or f"shot{index}.png")
        command = [
            chromium,
            *HEADLESS_FLAGS,
            f"--user-data-dir={tmp_path / f'chromium-profile{index}'}",
            f"--window-size={WINDOW[0]},{WINDOW[1]}",
            f"--screenshot={out}",
            f"--virtual-time-budget={budget_ms}",
            url,
        ]
        subprocess.run(command, capture_output=True, timeout=60, check=False)
        assert out.is_file(), f"chromium wrote no screenshot of {url}"
        if os.environ.get("TEACHBOT_KEEP_SCREENSHOTS"):
            keep = Path(os.environ["TEACHBOT_KEEP_SCREENSHOTS"])
            keep.mkdir(parents=True, exist_ok=True)
            shutil.copy(out, keep / out.name)
        return np.asarray(Image.open(out).convert("RGB")).astype(int)

    return take


def blue_mask(image: np.ndarray) -> np.ndarray:
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return (b > 110) & (b - r > 60) & (b - g > 40)


def red_mask(image: np.ndarray) -> np.ndarray:
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return (r > 110) & (r - g > 70) & (r - b > 70)


def dark_mask(image: np.ndarray) -> np.ndarray:
    """Caption text (the only near-black things below meshcat's control bar)."""
    mask = image.max(axis=-1) < 80
    mask[:30] = False
    return mask


@pytest.fixture
def demo_scene() -> Scene:
    return Scene(
        "cylinder_on_box",
        Placement("builtin:box"),
        Placement("builtin:cylinder", Pose([0.02, -0.01, 0.1005])),
        relation="on top",
    )


@pytest.fixture
def neighbour_scene() -> Scene:
    return Scene(
        "cup_beside_bowl",
        Placement("builtin:bowl"),
        Placement("builtin:open_cup", Pose([0.15, 0.02, 0.0])),
        relation="next to",
    )


def _opened() -> Iterator:
    opened = open_viewer()
    assert opened.available, opened.message
    try:
        yield opened
    finally:
        opened.close()


@pytest.fixture
def viewer() -> Iterator:
    """A fresh viewer with its own server."""
    yield from _opened()


@pytest.fixture(scope="module")
def shared_viewer() -> Iterator:
    """One viewer for a module's tests, as a teaching session uses one for every query."""
    yield from _opened()
