"""Neighbour retrieval of the teaching path at a lifetime's size: what the store keeps.

`Store.nearest_scenes` keeps D prepared by the metric and D's ids between queries; these
tests check that what it keeps never changes an answer: the same neighbours as the metric
over freshly read descriptors, after this connection or another one wrote to the file.
"""

from __future__ import annotations

import numpy as np
import pytest
from standin import block_scene

from teachbot.metrics import make_metric
from teachbot.store import Store
from teachbot.store.building import populate

pytestmark = pytest.mark.real_metrics


def _database(path, n=120, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.random((n, 39))
    relations = [f"r{i % 3}" for i in range(n)]
    X[:, 0] += np.arange(n) % 3  # three relations the metric can tell apart
    scenes = [block_scene(f"s{i}", 0.01 * i, r) for i, r in enumerate(relations)]
    Y = (np.array(relations)[:, None] == np.array(relations)[None, :]).astype(float)
    prior = make_metric("lmnn").fit(X, Y)
    store = Store.create_empty(path)
    ids = populate(store, scenes, X, prior, preset="iros2017")
    return store, ids, X, prior


def _brute(prior, X_query, X_database, ids, k, exclude=()):
    keep = [i for i, scene_id in enumerate(ids) if scene_id not in set(exclude)]
    _, idx = prior.kneighbors(X_query, X_database[keep], k)
    return np.asarray(ids)[keep][idx]


def test_nearest_scenes_match_the_metric_and_skip_excluded(tmp_path):
    store, ids, X, prior = _database(tmp_path / "db.sqlite")
    with store:
        prior_id = store.prior_metric_id()
        queries = X[[3, 50, 77]] + 0.01
        _, got = store.nearest_scenes(prior_id, queries, ids, 8, "iros2017")
        np.testing.assert_array_equal(got, _brute(prior, queries, X, ids, 8))
        excluded = {int(got[0, 0]), int(got[1, 3])}
        _, again = store.nearest_scenes(prior_id, queries, ids, 8, "iros2017", exclude=excluded)
        np.testing.assert_array_equal(again, _brute(prior, queries, X, ids, 8, excluded))
        assert not excluded & set(again.ravel().tolist())


def test_what_is_kept_follows_writes_of_this_and_other_connections(tmp_path):
    path = tmp_path / "db.sqlite"
    store, ids, X, prior = _database(path)
    rng = np.random.default_rng(1)
    with store:
        prior_id = store.prior_metric_id()
        query = X[[10]] + 0.02
        assert store.scene_ids() == ids
        store.nearest_scenes(prior_id, query, store.scene_ids(), 8, "iros2017")
        # another process adds scenes right beside the query
        with Store.open(path, create=False) as other:
            new = [
                other.add_scene(block_scene(f"n{i}", 5 + i, "r1"), relation="r1") for i in range(3)
            ]
            X_new = query + rng.normal(0, 1e-4, (3, 39))
            other.put_descriptors(new, X_new, "iros2017")
        grown = store.scene_ids()
        assert grown == ids + new
        _, got = store.nearest_scenes(prior_id, query, grown, 8, "iros2017")
        assert set(new) <= set(got[0, :3].tolist())
        np.testing.assert_array_equal(got, _brute(prior, query, np.vstack([X, X_new]), grown, 8))
        # this connection deletes one: D no longer grows at its end, D is prepared afresh
        store.execute("DELETE FROM descriptors WHERE scene_id = ?", (new[0],))
        store.execute("DELETE FROM scenes WHERE id = ?", (new[0],))
        shrunk = store.scene_ids()
        assert shrunk == ids + new[1:]
        _, got = store.nearest_scenes(prior_id, query, shrunk, 8, "iros2017")
        assert new[0] not in got


def test_a_deleted_scene_id_is_never_given_again(tmp_path):
    """What the store keeps per scene id (descriptors, D prepared by a metric) stays right
    when the last scene is deleted, by this connection or another, and a new one added:
    SQLite would give the new row the deleted row's id unless the key is AUTOINCREMENT."""
    path = tmp_path / "db.sqlite"
    store, _, X, _ = _database(path)
    with store:
        prior_id = store.prior_metric_id()
        query = X[[5]] + 0.01
        for writer in ("this", "other"):
            last = store.scene_ids()[-1]
            store.descriptors(store.scene_ids(), "iros2017")
            store.nearest_scenes(prior_id, query, store.scene_ids(), 8, "iros2017")
            other = store if writer == "this" else Store.open(path, create=False)
            try:
                other.execute("DELETE FROM descriptors WHERE scene_id = ?", (last,))
                other.execute("DELETE FROM labels WHERE scene_a = ? OR scene_b = ?", (last, last))
                other.execute("DELETE FROM scenes WHERE id = ?", (last,))
                new = other.add_scene(block_scene(f"new-{writer}", 9.0, "r2"), relation="r2")
                other.put_descriptors([new], query + 1e-5, "iros2017")
            finally:
                if other is not store:
                    other.close()
            assert new > last
            np.testing.assert_allclose(store.descriptors([new], "iros2017"), query + 1e-5)
            _, got = store.nearest_scenes(prior_id, query, store.scene_ids(), 8, "iros2017")
            assert got[0, 0] == new
