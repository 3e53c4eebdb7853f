"""`teachbot teach` on the command line: options reach the app, bad input exits 2."""

from __future__ import annotations

import pytest

from teachbot.cli import main
from teachbot.imitation import SearchOptions
from teachbot.scene import save_scene
from teachbot.tui import TeachApp


@pytest.fixture
def captured(monkeypatch):
    """Replace `TeachApp.run` by a recorder of the app it would have run."""
    apps: list[TeachApp] = []
    monkeypatch.setattr(TeachApp, "run", lambda self, *a, **k: apps.append(self))
    monkeypatch.setattr("teachbot.cli.teach.require_terminal", lambda: None)  # tests have none
    return apps


def test_options_reach_the_app(captured, db_path, tmp_path):
    from tui_scenes import demo_sets

    paths = []
    for scene in demo_sets()[0].scenes[:2]:
        paths.append(tmp_path / f"{scene.name}.json")
        save_scene(scene, paths[-1])
    main(
        [
            "teach",
            "--db",
            str(db_path),
            "--no-viewer",
            "--demos",
            str(paths[0]),
            str(paths[1]),
            "--relation",
            "high above",
            "--teacher",
            "bo",
        ]
    )
    (app,) = captured
    assert [s.name for s in app.options.demos] == ["high_above_00", "high_above_01"]
    assert app.options.relation == "high above" and app.options.teacher == "bo"
    assert app.viewer.url is None  # --no-viewer: the null viewer
    assert app.backend.path == db_path
    assert app.options.search_options == SearchOptions.placement()
    options = app.options.search_options
    assert options.match_tilt and options.require_support and options.require_stable


def test_review_and_resume_flags(captured, db_path):
    main(["teach", "--db", str(db_path), "--no-viewer", "--review"])
    main(["teach", "--db", str(db_path), "--no-viewer", "--resume"])
    assert captured[0].options.review and not captured[0].options.resume
    assert captured[1].options.resume
    main(["teach", "--db", str(db_path), "--no-viewer", "--review", "--paper-search"])
    assert captured[2].options.search_options == SearchOptions.paper() == SearchOptions()


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--demos", "missing.json"], "no such file or folder"),
        (["--resume", "--demos", "{scene}"], "--resume"),
        (["{scene}"], "after --demos"),
        (["--review", "--resume"], "--review"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(
    arguments, message, captured, db_path, tmp_path, capsys
):
    from tui_scenes import demo_sets

    scene_path = tmp_path / "demo.json"
    save_scene(demo_sets()[0].scenes[0], scene_path)
    arguments = [a.replace("{scene}", str(scene_path)) for a in arguments]
    with pytest.raises(SystemExit) as exit_info:
        main(["teach", "--db", str(db_path), "--no-viewer", *arguments])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and message in err and "\n" not in err
    assert not captured


def test_a_foreign_database_file_is_refused(captured, tmp_path, capsys):
    path = tmp_path / "notes.sqlite"
    path.write_text("not a database")
    with pytest.raises(SystemExit) as exit_info:
        main(["teach", "--db", str(path), "--no-viewer"])
    assert exit_info.value.code == 2
    assert path.read_text() == "not a database"


def test_help_lists_the_options(capsys):
    try:
        main(["teach", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    for option in (
        "--db",
        "--demos",
        "--relation",
        "--teacher",
        "--no-viewer",
        "--resume",
        "--review",
        "--meshcat",
    ):
        assert option in out


def test_first_use_builds_the_database_with_progress(captured, tmp_path, monkeypatch, capsys):
    from tui_scenes import build_small_database

    import teachbot.store.building as building

    monkeypatch.setattr(
        building,
        "build_default_database",
        lambda path, progress=None: build_small_database(path),
    )
    path = tmp_path / "fresh" / "teachbot.sqlite"
    main(["teach", "--db", str(path), "--no-viewer"])
    assert path.exists()
    assert "built-in database ready" in capsys.readouterr().err
    (app,) = captured
    assert app.backend.path == path


def test_without_a_terminal_it_says_so_and_exits_2(db_path, tmp_path):
    import subprocess
    import sys

    # stdin from /dev/null: the app would wait for keys forever.
    done = subprocess.run(
        [sys.executable, "-m", "teachbot", "teach", "--db", str(db_path), "--no-viewer"],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "terminal" in lines[0]


def test_quitting_mid_session_says_how_to_resume(captured, db_path, capsys, monkeypatch):
    from teachbot.store import Store
    from teachbot.teaching import TeachingSession

    def run_and_leave_a_session(self, *args, **kwargs):
        from tui_scenes import demo_sets

        store = Store.open(db_path, create=False)
        self.session = TeachingSession.start(store, "high above", "ada", demo_sets()[0].scenes, 3)
        store.close()

    monkeypatch.setattr(TeachApp, "run", run_and_leave_a_session)
    main(["teach", "--db", str(db_path), "--no-viewer"])
    err = capsys.readouterr().err
    assert "teachbot teach --resume" in err and "'high above'" in err
