"""Snapshots of the main screens at 80×24 (pytest-textual-snapshot).

Deterministic: the database is opened by a relative path, the store's clock is fixed, the
search is tiny and seeded, and every worker has finished before the picture is taken.
Regenerate with ``pytest tests/tui --snapshot-update`` and look at the SVGs.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from tui_helpers import settle

FIXED_TIME = "2026-01-02T03:04:05+00:00"


@pytest.fixture
def snapshot_app(make_app, db_path: Path, monkeypatch):
    """``make_app`` on ``teachbot.sqlite`` in the working folder, with a fixed clock."""
    import teachbot.store.database
    import teachbot.store.schema
    import teachbot.teaching

    for module in (teachbot.store.schema, teachbot.store.database, teachbot.teaching):
        if hasattr(module, "now"):
            monkeypatch.setattr(module, "now", lambda: FIXED_TIME)
    monkeypatch.chdir(db_path.parent)
    return lambda **options: make_app(path=Path(db_path.name), **options)


def driver(*keys: str):
    """A ``run_before`` that presses ``keys``, letting workers finish after each."""

    async def run_before(pilot) -> None:
        await settle(pilot)
        for key in keys:
            await pilot.press(key)
            await settle(pilot)

    return run_before


START = ("enter", "enter", "enter")  # first demo set, its relation, the teacher


def test_start_screen(snap_compare, snapshot_app):
    assert snap_compare(snapshot_app(), terminal_size=(80, 24), run_before=driver())


def test_queries_screen(snap_compare, snapshot_app):
    app = snapshot_app()
    assert snap_compare(app, terminal_size=(80, 24), run_before=driver(*START, "y", "space", "n"))


def test_help_screen(snap_compare, snapshot_app):
    app = snapshot_app()
    assert snap_compare(app, terminal_size=(80, 24), run_before=driver(*START, "question_mark"))


def test_decision_screen_local_metric(snap_compare, snapshot_app):
    app = snapshot_app()
    keys = (*START, "n", "n", "n", "n", "enter")
    assert snap_compare(app, terminal_size=(80, 24), run_before=driver(*keys))


def test_placement_screen(snap_compare, snapshot_app):
    app = snapshot_app()
    keys = (*START, "y", "y", "y", "y", "enter", "enter")
    assert snap_compare(app, terminal_size=(80, 24), run_before=driver(*keys))


def test_summary_screen(snap_compare, snapshot_app):
    app = snapshot_app()
    keys = (*START, "y", "y", "y", "y", "enter", "enter", "p", "g")
    assert snap_compare(app, terminal_size=(80, 24), run_before=driver(*keys))


def test_review_screen(snap_compare, snapshot_app, db_path):
    from tui_scenes import SEARCH_OPTIONS, demo_sets

    from teachbot.geometry import load_model
    from teachbot.store import Store
    from teachbot.teaching import TeachingSession

    # One finished session and one left midway, made without the app.
    with Store.open(db_path, create=False) as store:
        sets = demo_sets()
        done = TeachingSession.start(store, "high above", "ada", sets[0].scenes, 3)
        for answer in (True, False, True, True):
            done.answer(answer)
        done.decide()
        done.imitate(
            load_model("builtin:tui_small_box"), load_model("builtin:tui_cup"), SEARCH_OPTIONS
        )
        done.score(0.5)
        done.finish()
        TeachingSession.start(store, "diagonal", "bo", sets[1].scenes, 3).answer(True)
    app = snapshot_app(review=True)
    assert snap_compare(app, terminal_size=(80, 24), run_before=driver("down"))
