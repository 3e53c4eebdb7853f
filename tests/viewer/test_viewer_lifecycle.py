"""No meshcat server outlives its viewer, and viewer trouble never reaches the caller."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from teachbot.viewer import NullViewer, open_viewer

GONE_WITHIN = 5.0  # s


def process_gone(pid: int) -> bool:
    """True once ``pid`` has exited (a zombie nobody reaped counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


def wait_gone(pid: int, timeout: float = GONE_WITHIN) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process_gone(pid):
            return True
        time.sleep(0.05)
    return process_gone(pid)


def test_close_stops_the_server():
    viewer = open_viewer()
    assert viewer.available, viewer.message
    pid = viewer.server_pid
    assert not process_gone(pid)
    viewer.close()
    assert process_gone(pid)
    viewer.close()  # idempotent
    assert not viewer.available


OPEN_AND_LEAVE = textwrap.dedent(
    """
    import sys, time
    from teachbot.viewer import open_viewer
    viewer = open_viewer()
    assert viewer.available, viewer.message
    print(viewer.server_pid, flush=True)
    if sys.argv[1] == "wait":
        time.sleep(60)
    """
)


def start_child(mode: str) -> tuple[subprocess.Popen, int]:
    child = subprocess.Popen(
        [sys.executable, "-c", OPEN_AND_LEAVE, mode], stdout=subprocess.PIPE, text=True
    )
    line = child.stdout.readline()
    assert line.strip().isdigit(), f"the child printed {line!r}"
    return child, int(line)


def test_interpreter_exit_without_close_stops_the_server():
    child, pid = start_child("exit")
    assert child.wait(timeout=30) == 0
    assert wait_gone(pid), f"meshcat server {pid} outlived the interpreter"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL])
def test_killed_interpreter_leaves_no_server(signum):
    child, pid = start_child("wait")
    child.send_signal(signum)
    child.wait(timeout=30)
    assert child.returncode == -signum
    # SIGTERM: the handler stops it; SIGKILL: the server notices its parent is gone.
    assert wait_gone(pid), f"meshcat server {pid} outlived a {signal.Signals(signum).name}"


def test_a_dead_server_turns_the_viewer_into_a_no_op(demo_scene, neighbour_scene):
    messages: list[str] = []
    viewer = open_viewer(notify=messages.append)
    try:
        viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
        os.kill(viewer.server_pid, signal.SIGKILL)
        assert wait_gone(viewer.server_pid)
        started = time.monotonic()
        viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 2 of 8")
        viewer.show_scene(demo_scene, "again")
        assert "NullViewer" not in type(viewer).__name__
        assert time.monotonic() - started < 2.0
        assert not viewer.available
        assert "stopped" in viewer.message
        assert messages == [viewer.message]  # said once
        assert "No 3-D view" in viewer.static_html()
    finally:
        viewer.close()


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_connecting_to_nothing_fails_fast():
    started = time.monotonic()
    viewer = open_viewer(url=f"tcp://127.0.0.1:{free_port()}")
    assert isinstance(viewer, NullViewer)
    assert "no meshcat server" in viewer.message
    assert time.monotonic() - started < 3.0


def test_a_port_held_by_something_else_is_reported():
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        port = listener.getsockname()[1]
        viewer = open_viewer(url=f"tcp://127.0.0.1:{port}")
    assert isinstance(viewer, NullViewer)
    assert "does not answer like meshcat" in viewer.message


def test_connecting_to_a_running_server_leaves_it_running(demo_scene):
    owner = open_viewer()
    try:
        guest = open_viewer(url=owner.zmq_url)
        assert guest.available, guest.message
        assert guest.url == owner.url
        assert guest.server_pid is None
        guest.show_scene(demo_scene, "from the guest")
        guest.close()
        assert not process_gone(owner.server_pid)
        owner.show_scene(demo_scene, "still here")
        assert owner.available
    finally:
        owner.close()


def test_missing_meshcat_gives_a_null_viewer(monkeypatch):
    monkeypatch.setitem(sys.modules, "meshcat", None)
    viewer = open_viewer()
    assert isinstance(viewer, NullViewer)
    assert "meshcat is not installed" in viewer.message


def test_disabled_viewer_shows_nothing(demo_scene, neighbour_scene):
    viewer = open_viewer(enabled=False)
    assert isinstance(viewer, NullViewer) and viewer.url is None
    viewer.show_pair(demo_scene, neighbour_scene, "demo 1 / 1", "neighbour 1 of 8")
    viewer.show_result(demo_scene, [], "result")
    assert [what for what, _ in viewer.shown] == ["scenes", "result"]
    viewer.close()


def test_calls_from_several_threads_are_serialised(viewer, demo_scene, neighbour_scene):
    errors: list[BaseException] = []

    def work(index: int) -> None:
        try:
            for step in range(5):
                viewer.show_pair(demo_scene, neighbour_scene, f"demo {index}", f"neighbour {step}")
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=30)
    assert not errors
    assert viewer.available, viewer.message
