"""Fixtures for the teaching-app tests: a small database and a way to drive the app."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from tui_scenes import BASE_RELATIONS, demo_sets, make_scenes

from teachbot.imitation import Grid
from teachbot.store import Store
from teachbot.tui import TeachApp, TeachBackend, TeachOptions
from teachbot.viewer import NullViewer

# A tiny pose search: 5 × 5 × 3 translations × 2 rotations = 150 poses.
SEARCH_OPTIONS = {
    "grid": Grid(x=(-0.10, 0.10), y=(-0.10, 0.10), z=(0.0, 0.10), step=0.05),
    "rotations": 2,
    "top": 2,
    "workers": 1,
}
NEIGHBOURS = 3  # Q per demo: three demos ask at most nine queries


def _build_database(path: Path) -> None:
    from teachbot.metrics import baseline
    from teachbot.store.building import populate

    scenes = make_scenes(BASE_RELATIONS, per_relation=10)
    X = np.array([scene.descriptor() for scene in scenes])
    prior = baseline("chi2").fit(X)
    with Store.create_empty(path) as store:
        populate(store, scenes, X, prior)


@pytest.fixture(scope="session")
def template_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A database of 30 scenes of three relations with a χ² prior, built once."""
    path = tmp_path_factory.mktemp("template") / "small.sqlite"
    _build_database(path)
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
        options.setdefault("search_options", dict(SEARCH_OPTIONS))
        options.setdefault("neighbours", NEIGHBOURS)
        backend = TeachBackend(store, demo_sets=demo_sets)
        return TeachApp(backend, NullViewer(), TeachOptions(**options))

    yield build
    for store in stores:
        store.close()
