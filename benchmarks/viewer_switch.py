"""Time to switch the meshcat view from one neighbour query to the next.

A teaching session shows a demo beside one retrieved neighbour after another.  This runs
such a sequence with household objects (`teachbot.datasets.objects` when present, else the
geometry built-ins bowl, open_cup, box, cylinder, plate) against a fresh viewer, with a
headless Chromium page connected to it when Chromium is installed (so the server really
forwards every message to a browser):

* ``first_upload``: the first time each pair of models is shown (meshes uploaded);
* ``cached_switch``: later queries over the same models at new poses, with a new caption
  each time (only transforms, visibility and the caption texture are sent);
* ``cached_switch_until_drawn``: from the same call until the open page has received every
  command and drawn two frames after them (headless Chromium renders in software, and the
  page is polled over DevTools, so this is an upper bound of what a teacher waits).

Goal: a cached switch under 100 ms.  Times are wall-clock, measured at the caller (each
request waits for the server's reply).

Run:  python benchmarks/viewer_switch.py [--queries 200]
Writes benchmarks/results/viewer_switch.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from teachbot.geometry import Pose, load_model
from teachbot.scene import Placement, Scene
from teachbot.viewer import open_viewer

ROOT = Path(__file__).resolve().parent
RESULTS = ROOT / "results" / "viewer_switch.json"
GOAL_MS = 100.0
FALLBACK_MODELS = ("bowl", "open_cup", "box", "cylinder", "plate")


def household_models() -> list[str]:
    try:
        from teachbot.datasets.objects import HOUSEHOLD_OBJECTS
    except ImportError:
        return [f"builtin:{name}" for name in FALLBACK_MODELS]
    return [f"builtin:{name}" for name in HOUSEHOLD_OBJECTS]


def neighbour(models: list[str], index: int, rng: np.random.Generator) -> Scene:
    reference = models[index % len(models)]
    moving = models[(3 * index + 1) % len(models)]
    width = float(load_model(reference).extents[0])
    offset = [rng.uniform(0.5, 0.8) * width, rng.uniform(-0.05, 0.05), 0.0]
    yaw = rng.uniform(-np.pi, np.pi)
    rotation = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    return Scene(f"n{index}", Placement(reference), Placement(moving, Pose(offset, rotation)))


def open_page(url: str):
    """A headless Chromium tab on the view, or None without Chromium."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        return None
    sys.path.insert(0, str(ROOT.parent))
    from tests.viewer.browser import HeadlessPage

    page = HeadlessPage(
        chromium, url, Path(tempfile.mkdtemp(prefix="teachbot-bench-")), (1200, 700)
    )
    page.wait_for("window.viewer && viewer.connection && viewer.connection.readyState == 1")
    time.sleep(1.0)  # the server's replay of the current scene arrives
    return page


def summary(times_ms: list[float]) -> dict[str, float]:
    values = np.asarray(times_ms)
    return {
        "count": len(values),
        "median_ms": float(np.median(values)),
        "p95_ms": float(np.percentile(values, 95)),
        "max_ms": float(values.max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=200)
    parser.add_argument("--no-browser", action="store_true")
    args = parser.parse_args()

    models = household_models()
    for spec in models:  # build meshes before timing: that is the dataset's cost, not the view's
        load_model(spec)
    demo = Scene(
        "demo", Placement("builtin:box"), Placement("builtin:cylinder", Pose([0.02, -0.01, 0.1005]))
    )
    rng = np.random.default_rng(0)
    viewer = open_viewer()
    if not viewer.available:
        raise SystemExit(f"no viewer: {viewer.message}")
    page = None if args.no_browser else open_page(viewer.url)
    first, cached, cached_commands, drawn = [], [], [], []
    try:
        seen: set[tuple[str, str]] = set()
        for index in range(args.queries):
            scene = neighbour(models, index, rng)
            key = (scene.reference.model, scene.object.model)
            sent = viewer.commands_sent
            received = page.messages_received() if page is not None else 0
            started = time.perf_counter()
            viewer.show_pair(demo, scene, "demo 1 / 1", f"neighbour {index + 1} of {args.queries}")
            elapsed = (time.perf_counter() - started) * 1000
            (cached if key in seen else first).append(elapsed)
            if page is not None:
                page.wait_until_drawn(received + viewer.commands_sent - sent)
                if key in seen:
                    drawn.append((time.perf_counter() - started) * 1000)
            if key in seen:
                cached_commands.append(viewer.commands_sent - sent)
            seen.add(key)
        assert viewer.available, viewer.message
    finally:
        viewer.close()
        if page is not None:
            page.close()

    result = {
        "benchmark": "viewer_switch",
        "models": len(models),
        "household_library": "teachbot.datasets.objects"
        if len(models) > len(FALLBACK_MODELS)
        else "geometry built-ins",
        "browser_connected": page is not None,
        "first_upload": summary(first),
        "cached_switch": summary(cached),
        "commands_per_cached_switch": float(np.mean(cached_commands)),
        # Until the open page has received every command and drawn two frames (software
        # rendering in headless Chromium; polled over DevTools, so an upper bound).
        "cached_switch_until_drawn": summary(drawn) if drawn else None,
        "goal_cached_ms": GOAL_MS,
        "meets_goal": summary(cached)["p95_ms"] < GOAL_MS,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            # Other work on the machine inflates every number here.
            "load_average_1min": os.getloadavg()[0],
        },
    }
    result["first_over_cached_median"] = (
        result["first_upload"]["median_ms"] / result["cached_switch"]["median_ms"]
    )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(
        f"viewer switch ({len(models)} household models, browser connected: "
        f"{result['browser_connected']}):\n"
        f"  first upload  median {result['first_upload']['median_ms']:.1f} ms, "
        f"p95 {result['first_upload']['p95_ms']:.1f} ms  (n={len(first)})\n"
        f"  cached switch median {result['cached_switch']['median_ms']:.1f} ms, "
        f"p95 {result['cached_switch']['p95_ms']:.1f} ms, max "
        f"{result['cached_switch']['max_ms']:.1f} ms  (n={len(cached)}; goal < {GOAL_MS:g} ms), "
        f"{result['commands_per_cached_switch']:.1f} commands each"
    )
    if drawn:
        until = result["cached_switch_until_drawn"]
        print(
            f"  until drawn in the open page: median {until['median_ms']:.1f} ms, "
            f"p95 {until['p95_ms']:.1f} ms"
        )
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
