"""Fixtures for the teaching-app tests: a small database and a way to drive the app."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from tui_scenes import NEIGHBOURS, SEARCH_OPTIONS, build_small_database, demo_sets

from teachbot.store import Store
from teachbot.tui import TeachApp, TeachBackend, TeachOptions
from teachbot.viewer import NullViewer


@pytest.fixture(scope="session")
def template_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A database of 30 scenes of three relations with a χ² prior, built once."""
    path = tmp_path_factory.mktemp("template") / "small.sqlite"
    build_small_database(path)
    return path


@pytest.fixture
def db_path(template_db: Path, tmp_path: Path) -> Path:
    """A fresh copy of the small database for one test."""
    path = tmp_path / "teachbot.sqlite"
    shutil.copy(template_db, path)
    return path


@pytest.fixture
def make_app(db_path: Path):
    """Build a `TeachApp` on the small database (stores are closed after the test)."""
    stores: list[Store] = []

    def build(path: Path | None = None, **options) -> TeachApp:
        store = Store.open(path or db_path, create=False)
        stores.append(store)
        options.setdefault("teacher", "ada")
        options.setdefault("search_options", SEARCH_OPTIONS)
        options.setdefault("neighbours", NEIGHBOURS)
        backend = TeachBackend(store, demo_sets=demo_sets)
        return TeachApp(backend, NullViewer(), TeachOptions(**options))

    yield build
    for store in stores:
        store.close()
