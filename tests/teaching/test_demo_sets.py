"""The start screen's built-in demo sets live in the knowledge base (schema 6).

Made once (when the default database is built, or on the first start with a database that
has none), read afterwards without generating the dataset; rows from someone else's file
are parsed and checked, and bad ones made again; a version-5 file is migrated; `db export`
copies them, `db digest` covers them, `db import` into an existing database leaves them.
"""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest
from standin import block_scene, make_store, run_main

from teachbot.errors import InputError
from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene
from teachbot.store import APPLICATION_ID, SCHEMA_VERSION, Store, demo_sets, schema
from teachbot.store.copying import content_digest, copy_database
from teachbot.store.merging import import_database

DEMOS = [
    demo_sets.BuiltinDemos("lying on top", (block_scene("lying-1", 0.1, "lying on top"),)),
    demo_sets.BuiltinDemos(
        "next to", tuple(block_scene(f"next-{i}", 0.2 + i, "next to") for i in range(2))
    ),
]


class Generator:
    """Stands in for `demo_sets.generate` and counts its calls (``fail``: raises instead)."""

    def __init__(self, fail: bool = False) -> None:
        self.calls, self.fail = 0, fail

    def __call__(self, per_relation: int = 3, seed: int = 0):
        self.calls += 1
        if self.fail:
            raise AssertionError("the demo sets were generated again")
        return DEMOS


def as_json(sets):
    return [(s.relation, [scene.to_json() for scene in s.scenes]) for s in sets]


def test_made_once_then_read_from_the_database(db_location, monkeypatch):
    make_store(db_location, [0.0, 1.0], ["a", "b"])[0].close()
    first = Generator()
    monkeypatch.setattr(demo_sets, "generate", first)
    with Store.open(db_location, create=False) as store:
        made = demo_sets.builtin_demo_sets(store)
    assert first.calls == 1 and as_json(made) == as_json(DEMOS)
    monkeypatch.setattr(demo_sets, "generate", Generator(fail=True))
    with Store.open(db_location, create=False) as store:  # a second start
        again = demo_sets.builtin_demo_sets(store)
        assert store.query("SELECT COUNT(*) FROM demo_sets")[0][0] == 2
    assert as_json(again) == as_json(DEMOS)


def test_other_dataset_code_makes_them_again(db_location, monkeypatch):
    make_store(db_location, [0.0, 1.0], ["a", "b"])[0].close()
    generator = Generator()
    monkeypatch.setattr(demo_sets, "generate", generator)
    with Store.open(db_location, create=False) as store:
        demo_sets.write(store, "made by another teachbot's dataset code", DEMOS[:1])
        assert as_json(demo_sets.builtin_demo_sets(store)) == as_json(DEMOS)
        assert generator.calls == 1
        keys = {r[0] for r in store.query("SELECT fingerprint FROM demo_sets")}
        assert keys == {demo_sets.fingerprint()}  # replaced, not kept beside


def foreign_rows():
    """Rows a crafted file may hold: each must be refused on reading."""
    good = json.dumps([DEMOS[0].scenes[0].to_json()])
    mesh = DEMOS[0].scenes[0].to_json() | {
        "object": {"model": "/etc/passwd.obj", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0]}
    }
    tilted = DEMOS[0].scenes[0].to_json()
    tilted["object"] = dict(tilted["object"], rotation=[2.0, 0, 0, 0])
    return {
        "not JSON": [("r", "{not json")],
        "deep JSON": [("r", "[" * 100_000)],
        "no scenes": [("r", "[]")],
        "a mesh path": [("r", json.dumps([mesh]))],
        "an unknown model": [("r", good.replace("builtin:test-block", "builtin:no-such"))],
        "a bad quaternion": [("r", json.dumps([tilted]))],
        "an empty relation": [("", good)],
        "a gap in positions": [("r", good), ("r", good)],
    }


@pytest.mark.parametrize("case", list(foreign_rows()))
def test_someone_elses_rows_are_checked_and_made_again(tmp_path, monkeypatch, case):
    path = tmp_path / "theirs.sqlite"
    make_store(path, [0.0, 1.0], ["a", "b"])[0].close()
    key = demo_sets.fingerprint()
    with sqlite3.connect(path) as connection:
        for position, (relation, scenes) in enumerate(foreign_rows()[case]):
            position *= 2 if case == "a gap in positions" else 1
            connection.execute(
                "INSERT INTO demo_sets VALUES (?, ?, ?, ?, 'now')",
                (key, position, relation, scenes),
            )
    connection.close()
    generator = Generator()
    monkeypatch.setattr(demo_sets, "generate", generator)
    with Store.open(path, create=False) as store:
        assert demo_sets.read(store, key) is None
        assert as_json(demo_sets.builtin_demo_sets(store)) == as_json(DEMOS)
        assert as_json(demo_sets.read(store, key)) == as_json(DEMOS)  # replaced
    assert generator.calls == 1


def make_v5(path):
    """A version-5 file with a scene, as teachbot made it before the demo sets moved in."""
    connection = sqlite3.connect(path, isolation_level=None)
    for version in range(1, 6):
        schema.MIGRATIONS[version][1](connection)
        connection.execute(
            "INSERT INTO migrations VALUES (?, 'old', '2026-01-01T00:00:00+00:00')", (version,)
        )
    connection.execute("INSERT INTO objects(id, spec, name) VALUES (1, 'builtin:test-block', 'b')")
    connection.execute(
        "INSERT INTO scenes(id, name, reference_id, object_id, poses, relation, source,"
        " scene_json, content_hash, created) VALUES (1, 's', 1, 1, '{}', 'a', 'dataset', ?,"
        " 'hash', 'then')",
        (json.dumps(block_scene("s", 0.0, "a").to_json()),),
    )
    connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    connection.execute("PRAGMA user_version = 5")
    connection.close()


def test_a_version_5_file_is_migrated_and_its_side_file_ignored(tmp_path, monkeypatch):
    path = tmp_path / "teachbot.sqlite"
    make_v5(path)
    side = tmp_path / "teachbot.sqlite.demos.json"  # where teachbot kept them before
    side.write_text(json.dumps({"format": "teachbot-demo-sets/1", "key": "x", "sets": []}))
    generator = Generator()
    monkeypatch.setattr(demo_sets, "generate", generator)
    with Store.open(path, create=False) as store:
        assert store.schema_version == SCHEMA_VERSION == 7
        versions = [r[0] for r in store.query("SELECT version FROM migrations ORDER BY version")]
        assert versions == [1, 2, 3, 4, 5, 6, 7]
        assert store.scene_names(store.scene_ids()) == ["s"]
        assert as_json(demo_sets.builtin_demo_sets(store)) == as_json(DEMOS)
    monkeypatch.setattr(demo_sets, "generate", Generator(fail=True))
    with Store.open(path, create=False) as store:
        assert as_json(demo_sets.builtin_demo_sets(store)) == as_json(DEMOS)
    assert generator.calls == 1 and json.loads(side.read_text())["key"] == "x"


def test_a_file_claiming_version_6_without_the_table_is_refused(tmp_path):
    path = tmp_path / "odd.sqlite"
    make_v5(path)
    with sqlite3.connect(path) as connection:
        connection.execute("PRAGMA user_version = 6")
    connection.close()
    before = path.read_bytes()
    with pytest.raises(InputError, match="demo_sets"):
        Store.open(path, create=False)
    assert path.read_bytes() == before


def test_the_default_database_is_built_with_them(tmp_path, monkeypatch):
    import teachbot.datasets
    from teachbot.datasets.synthetic import generate_dataset
    from teachbot.store.building import build_default_database

    small = generate_dataset(seed=3, scenes=12, held_out_per_relation=2)
    monkeypatch.setattr(teachbot.datasets, "default_dataset", lambda seed=0: small)
    monkeypatch.setattr(demo_sets, "generate", Generator(fail=True))
    build_default_database(tmp_path / "default.sqlite")
    with Store.open(tmp_path / "default.sqlite", create=False) as store:
        sets = demo_sets.builtin_demo_sets(store)
    held = [s for s, h in zip(small.scenes, small.held_out, strict=True) if h]
    assert len(sets) == 5 and all(len(s.scenes) == 2 for s in sets)
    assert [s.to_json() for d in sets for s in d.scenes] == [s.to_json() for s in held]


def test_export_copies_them_and_import_leaves_them(db_location, tmp_path, monkeypatch, capsys):
    make_store(db_location, [0.0, 1.0], ["a", "b"])[0].close()
    monkeypatch.setattr(demo_sets, "generate", Generator())
    with Store.open(db_location, create=False) as store:
        demo_sets.builtin_demo_sets(store)
        digest = content_digest(store)
        assert digest["tables"]["demo_sets"]["rows"] == 2
        copy_database(store, tmp_path / "copy.sqlite")
    with Store.open(tmp_path / "copy.sqlite", create=False) as copy:
        assert content_digest(copy) == digest
        monkeypatch.setattr(demo_sets, "generate", Generator(fail=True))
        assert as_json(demo_sets.builtin_demo_sets(copy)) == as_json(DEMOS)
    code, out, err = run_main(capsys, "db", "digest", "--db", str(db_location), "--json")
    assert code == 0 and json.loads(out)["tables"]["demo_sets"]["rows"] == 2, err

    other = tmp_path / "other.sqlite"
    make_store(other, [0.0, 1.0, 2.0], ["a", "b", "c"])[0].close()
    with Store.open(other, create=False) as theirs:
        demo_sets.write(theirs, "their key", DEMOS[1:])
    with Store.open(db_location, create=False) as store:
        import_database(store, other)
        assert content_digest(store)["tables"]["demo_sets"] == digest["tables"]["demo_sets"]


def test_a_read_only_database_still_shows_them(tmp_path, monkeypatch):
    path = tmp_path / "teachbot.sqlite"
    make_store(path, [0.0, 1.0], ["a", "b"])[0].close()
    generator = Generator()
    monkeypatch.setattr(demo_sets, "generate", generator)
    with Store.open(path, create=False) as store:
        store.execute("PRAGMA query_only = ON")  # as a read-only role on a server
        assert as_json(demo_sets.builtin_demo_sets(store)) == as_json(DEMOS)
        assert demo_sets.read(store, demo_sets.fingerprint()) is None
    assert generator.calls == 1


def test_scenes_are_kept_exactly():
    tilted = Scene(
        "tilted",
        Placement("builtin:test-block", Pose()),
        Placement("builtin:test-block", Pose(np.array([0.01, 0.02, 0.3]), [0.6, 0.8, 0.0, 0.0])),
        relation="upside down on top",
        source="synthetic",
    )
    text = json.dumps([tilted.to_json()])
    parsed = demo_sets.parse_row("upside down on top", text, "demo set 1")
    assert [s.to_json() for s in parsed.scenes] == [tilted.to_json()]


def test_the_app_reads_the_sets_of_its_databases_own_dataset_seed(db_location, monkeypatch):
    """A database built from another dataset seed keeps that seed's sets (the placement
    benchmark's ``--seed``), not seed 0's."""
    from teachbot.tui.backend import stored_demo_sets

    make_store(db_location, [0.0, 1.0], ["a", "b"])[0].close()
    seeds = []

    def generate(per_relation: int = 3, seed: int = 0):
        seeds.append(seed)
        return DEMOS

    monkeypatch.setattr(demo_sets, "generate", generate)
    with Store.open(db_location, create=False) as store:
        assert [s.relation for s in stored_demo_sets(store, seed=3)] == ["lying on top", "next to"]
        stored_demo_sets(store, seed=3)  # read, not made again
        keys = {r[0] for r in store.query("SELECT fingerprint FROM demo_sets")}
    assert seeds == [3]
    assert keys == {demo_sets.fingerprint(seed=3)}
