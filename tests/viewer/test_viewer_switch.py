"""Switching to the next query sends only what changed: meshes are uploaded once."""

from __future__ import annotations

from collections import Counter

from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene


def record_commands(viewer) -> list[tuple[str, str]]:
    """Make ``viewer`` log (command, path) of every request it sends."""
    sent: list[tuple[str, str]] = []
    forward = viewer._request

    def logging(frames: list[bytes]):
        sent.append((frames[0].decode(), frames[1].decode() if len(frames) > 1 else ""))
        return forward(frames)

    viewer._request = logging
    return sent


def neighbour(reference: str, moving: str, x: float) -> Scene:
    return Scene("n", Placement(reference), Placement(moving, Pose([x, 0.0, 0.0])))


def test_cached_switch_uploads_no_mesh(shared_viewer, demo_scene):
    first = neighbour("builtin:bowl", "builtin:open_cup", 0.15)
    other = neighbour("builtin:plate", "builtin:cylinder", 0.2)
    shared_viewer.show_pair(demo_scene, first, "demo 1 / 1", "neighbour 1 of 3")
    shared_viewer.show_pair(demo_scene, other, "demo 1 / 1", "neighbour 2 of 3")
    sent = record_commands(shared_viewer)

    # Back to the first pair of models at a new pose: their meshes are in the page already.
    shared_viewer.show_pair(
        demo_scene,
        neighbour("builtin:bowl", "builtin:open_cup", 0.14),
        "demo 1 / 1",
        "neighbour 3 of 3",
    )
    uploads = [path for command, path in sent if command == "set_object"]
    assert uploads == ["/meshcat/teachbot/caption1"]  # the new caption's texture only
    kinds = Counter(command for command, _ in sent)
    assert kinds["set_transform"] >= 2  # the neighbour's two objects moved
    assert sum(kinds.values()) <= 15
    # The demo is unchanged, so nothing about it is sent.
    assert not [path for _, path in sent if "/slot0/" in path or path.endswith("caption0")]


def test_showing_the_same_view_again_sends_nothing(shared_viewer, demo_scene, neighbour_scene):
    shared_viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
    sent = record_commands(shared_viewer)
    shared_viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
    assert sent == []
