"""`teachbot teach --demos` takes each path whole: spaces are part of file names."""

from __future__ import annotations

import pytest

from teachbot.cli import main
from teachbot.scene import save_scene
from teachbot.tui import TeachApp


@pytest.fixture(autouse=True)
def no_terminal_needed(monkeypatch):
    monkeypatch.setattr("teachbot.cli.teach.require_terminal", lambda: None)  # tests have none


def test_demo_paths_with_spaces(monkeypatch, db_path, tmp_path):
    from tui_scenes import demo_sets

    apps: list[TeachApp] = []
    monkeypatch.setattr(TeachApp, "run", lambda self, *a, **k: apps.append(self))
    folder = tmp_path / "sp ace"
    scene = demo_sets()[0].scenes[0]
    path = save_scene(scene, folder / "ok one.json")
    main(["teach", "--db", str(db_path), "--no-viewer", "--demos", str(path)])
    (app,) = apps
    assert [s.name for s in app.options.demos] == [scene.name]


def test_a_folder_with_spaces(monkeypatch, db_path, tmp_path):
    from tui_scenes import demo_sets

    apps: list[TeachApp] = []
    monkeypatch.setattr(TeachApp, "run", lambda self, *a, **k: apps.append(self))
    folder = tmp_path / "my demos"
    for scene in demo_sets()[0].scenes[:2]:
        save_scene(scene, folder / f"{scene.name}.json")
    main(["teach", "--db", str(db_path), "--no-viewer", "--demos", str(folder)])
    assert len(apps[0].options.demos) == 2


def test_missing_path_with_spaces_is_named_whole(db_path, tmp_path, capsys):
    with pytest.raises(SystemExit) as ended:
        missing = str(tmp_path / "no such.json")
        main(["teach", "--db", str(db_path), "--no-viewer", "--demos", missing])
    assert ended.value.code == 2
    assert f"no such file or folder: {tmp_path / 'no such.json'}" in capsys.readouterr().err
