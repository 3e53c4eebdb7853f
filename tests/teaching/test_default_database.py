"""The default database is built once, atomically, even with two processes starting at once."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from standin import make_store

from teachbot.store import Store
from teachbot.store.building import ensure_default_database

WORKER = Path(__file__).with_name("build_worker.py")


def two_builders_at_once(location, log: Path) -> int:
    """Two processes open ``location`` (missing or empty) at once; how many built it."""
    processes = [
        subprocess.Popen(
            [sys.executable, str(WORKER), str(location), str(log)],
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        for _ in range(2)
    ]
    for process in processes:
        out, err = process.communicate(timeout=120)
        assert process.returncode == 0 and out.strip() == "ok", err
    return len(log.read_text().split())


def test_two_processes_build_only_once(tmp_path):
    path, log = tmp_path / "sessions" / "teachbot.sqlite", tmp_path / "builds.log"
    builds = two_builders_at_once(path, log)
    assert builds == 1
    assert sorted(p.name for p in path.parent.iterdir()) == ["teachbot.sqlite"]
    with Store.open(path, create=False) as store:
        assert len(store.scene_ids()) == 3


def test_a_failed_build_leaves_nothing(tmp_path):
    path = tmp_path / "teachbot.sqlite"

    def crashing_builder(target, progress):
        store, _ = make_store(target, [0.0, 1.0], ["a", "b"])
        store.close()
        raise RuntimeError("power cut")

    with pytest.raises(RuntimeError, match="power cut"):
        ensure_default_database(path, builder=crashing_builder)
    # only the lock file stays (removing it after a failure could let two builds race)
    assert [p.name for p in tmp_path.iterdir()] == ["teachbot.sqlite.lock"]

    def builder(target, progress):
        make_store(target, [0.0, 1.0], ["a", "b"])[0].close()

    ensure_default_database(path, builder=builder)  # the next use builds it
    with Store.open(path, create=False) as store:
        assert len(store.scene_ids()) == 2


def test_leftovers_of_a_killed_build_are_removed(tmp_path):
    path = tmp_path / "teachbot.sqlite"
    stale = tmp_path / ".teachbot.sqlite.building-99999"
    stale.write_bytes(b"half a database")
    ensure_default_database(
        path, builder=lambda t, p: make_store(t, [0.0, 1.0], ["a", "b"])[0].close()
    )
    assert not stale.exists() and path.exists()
