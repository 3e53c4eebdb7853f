"""``teachbot view``: snapshots, the live server until Ctrl-C, saved sessions, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from urllib.request import urlopen

import numpy as np
import pytest

from teachbot.cli import main
from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene, save_scene
from tests.viewer.conftest import blue_mask, red_mask
from tests.viewer.test_viewer_lifecycle import wait_gone

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run(capsys, *args: str) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def scene_files(tmp_path: Path) -> list[Path]:
    return [EXAMPLES / "cylinder_on_box.json", EXAMPLES / "cup_beside_box.json"]


def test_html_snapshot_of_two_scenes(tmp_path, capsys):
    out = tmp_path / "view.html"
    code, _stdout, stderr = run(
        capsys, "view", *map(str, scene_files(tmp_path)), "--html", str(out)
    )
    assert code == 0, stderr
    page = out.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in page and "<script" in page
    assert "http://" not in page.split("<script>", 1)[0]  # self-contained: nothing to fetch
    # Every drawing command is inline (how it renders is checked in test_viewer_render): at least
    # two meshes per scene, two captions and the table.
    assert page.count('fetch("data:application/octet-binary;base64,') >= 7


def servers_started_by(parent: int) -> list[int]:
    """PIDs of the meshcat servers (teachbot's bridge) that process ``parent`` started."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(arg.endswith(b"_bridge.py") for arg in args) and str(parent).encode() in args:
            found.append(int(entry.name))
    return found


@pytest.mark.parametrize("ending", ["ctrl-c", "server dies"])
def test_live_view_prints_the_url_and_runs_until_stopped(tmp_path, ending):
    child = subprocess.Popen(
        [sys.executable, "-m", "teachbot", "view", str(EXAMPLES / "cylinder_on_box.json")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # As from a terminal: a pytest-xdist worker may run with SIGINT ignored, and a child
        # inherits that (then Ctrl-C could never stop it)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        url = child.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/static/"), url
        with urlopen(url, timeout=10) as response:  # the page is served
            assert b"MeshCat" in response.read()
        server_pids = servers_started_by(child.pid)
        assert len(server_pids) == 1
        if ending == "ctrl-c":
            child.send_signal(signal.SIGINT)
            assert child.wait(timeout=20) == 0
            assert "stopped" in child.stderr.read()
            assert wait_gone(server_pids[0])
        else:
            os.kill(server_pids[0], signal.SIGKILL)
            assert child.wait(timeout=20) == 1
            assert "the 3-D view stopped" in child.stderr.read()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "nothing to show"),
        (("missing.json",), "file not found"),
        (("--meshcat", "http://127.0.0.1:7000/static/", "x.json"), "zmq URL"),
        (("x.json", "--session", "1"), "not both"),
        (("--session", "1", "--db", "no-such.sqlite"), "no database"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "x.json").write_text((EXAMPLES / "cylinder_on_box.json").read_text())
    code, _stdout, stderr = run(capsys, "view", *args)
    assert code == 2
    assert message in stderr and len(stderr.strip().splitlines()) == 1


def test_unknown_mesh_is_bad_input(tmp_path, capsys):
    scene = Scene("odd", Placement("builtin:no_such_thing"), Placement("builtin:box"))
    path = save_scene(scene, tmp_path / "odd.json")
    code, _, stderr = run(capsys, "view", str(path), "--html", str(tmp_path / "o.html"))
    assert code == 2 and "no_such_thing" in stderr


def test_unreachable_meshcat_server_is_reported(tmp_path, capsys):
    code, _, stderr = run(
        capsys, "view", str(EXAMPLES / "cylinder_on_box.json"), "--meshcat", "tcp://127.0.0.1:1"
    )
    assert code == 1
    assert "no 3-D view" in stderr and "no meshcat server" in stderr


@pytest.fixture
def saved_session(db_location) -> tuple[Path, int]:
    """A database with four scenes and one session: a demo, two answered neighbours, and a
    placement result (on each back end)."""
    from teachbot.metrics import baseline
    from teachbot.store import Store
    from teachbot.store.building import populate
    from teachbot.teaching import TeachingSession

    def scene(name, reference, moving, at, relation):
        return Scene(name, Placement(reference), Placement(moving, Pose(at)), relation=relation)

    database = [
        scene("cyl_on_box", "builtin:box", "builtin:cylinder", [0.0, 0.0, 0.1005], "on top"),
        scene("cup_by_box", "builtin:box", "builtin:open_cup", [0.17, 0.0, 0.0], "next to"),
        scene("cup_by_bowl", "builtin:bowl", "builtin:open_cup", [0.14, 0.0, 0.0], "next to"),
    ]
    demo = scene("cup_in_bowl", "builtin:bowl", "builtin:open_cup", [0.0, 0.0, 0.004], "inside")
    path = db_location  # a file, and a PostgreSQL server database (tests/conftest.py)
    store = Store.create_empty(path)
    X = np.array([s.descriptor() for s in database])
    populate(store, database, X, baseline("euclidean").fit(X, np.eye(len(X))))
    session = TeachingSession.start(
        store, "inside", "tester", [demo], 2, descriptors=demo.descriptor()[None]
    )
    session.answer(True)
    session.answer(False)
    with store.transaction() as connection:
        connection.execute(
            "INSERT INTO results(session_id, metric_id, reference_model, object_model, pose,"
            " loss, collision_free, score, created) VALUES (?, NULL, ?, ?, ?, 0.1, 1, 1, 'now')",
            (
                session.id,
                "builtin:bowl",
                "builtin:open_cup",
                json.dumps(Pose([0.0, 0.0, 0.004]).to_json()),
            ),
        )
    session_id = session.id
    store.close()
    return path, session_id


def test_replays_a_saved_session(saved_session, tmp_path, capsys, screenshot):
    from teachbot.cli.view import session_view

    path, session_id = saved_session
    scenes, captions = session_view(path, session_id)
    assert captions[0] == "demo 1 / 1"
    assert captions[1:3] == ["neighbour 1 of 2: yes", "neighbour 2 of 2: no"]
    assert captions[3] == "result (score 1)"
    assert scenes[3].object.pose == Pose([0.0, 0.0, 0.004])

    out = tmp_path / "session.html"
    code, _, stderr = run(
        capsys, "view", "--session", str(session_id), "--db", str(path), "--html", str(out)
    )
    assert code == 0, stderr
    image = screenshot(out.as_uri(), name="session.png")
    quarter = image.shape[1] // 4
    for index in range(4):
        part = image[:, index * quarter : (index + 1) * quarter]
        assert blue_mask(part).sum() > 100, f"scene {index + 1} of 4 not drawn"
        assert red_mask(part).sum() > 50, f"scene {index + 1} of 4 not drawn"


def test_unknown_session_is_bad_input(saved_session, capsys):
    path, session_id = saved_session
    code, _, stderr = run(capsys, "view", "--session", str(session_id + 7), "--db", str(path))
    assert code == 2 and "no session" in stderr
