"""``teachbot retrain`` does no harm: the better of the current prior and the new metric stays."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from standin import StandInMetric, block_scene, line_descriptors, load_standin, make_store
from standin import run_main as run

import teachbot.store.database
import teachbot.store.retraining as retraining
from teachbot.errors import InputError
from teachbot.store import Store
from teachbot.store.retraining import retrain
from teachbot.teaching import TeachingSession


class FarthestMetric(StandInMetric):
    """A metric that gets neighbours exactly wrong: the farthest scenes come first."""

    name = "farthest"

    def pairwise(self, A, B=None) -> np.ndarray:
        return 1.0 / (1e-9 + super().pairwise(A, B))


@pytest.fixture
def database(tmp_path):
    store, _ = make_store(tmp_path / "db.sqlite", np.arange(16.0), ["a"] * 8 + ["b"] * 8)
    demos = [block_scene(f"stacked-{i}", 1.0 + i) for i in range(2)]
    session = TeachingSession.start(
        store, "stacked", "bo", demos, 4, descriptors=line_descriptors([2.2, 3.1])
    )
    yes = True
    while session.current is not None:
        session.answer(yes)
        yes = not yes
    session.finish()
    # an unfinished session: its labels are not in D and must not be counted
    open_session = TeachingSession.start(
        store, "open", "bo", [block_scene("open-0", 4.0)], 4, descriptors=line_descriptors([9.9])
    )
    open_session.answer(True)
    store.close()
    return tmp_path / "db.sqlite"


def test_the_old_prior_stays_when_the_new_metric_is_worse(database, monkeypatch):
    monkeypatch.setattr(retraining, "_make_metric", lambda kind: FarthestMetric())
    with Store.open(database, create=False) as store:
        old = store.prior_metric_id()
        metrics = store.count("metrics")
        report = retrain(store, "lmnn", seed=1)
        assert report["kept"] == "old" and not report["forced"]
        assert report["knn_success"]["after"] < report["knn_success"]["before"]
        assert store.prior_metric_id() == old == report["prior"]["id"]
        assert store.count("metrics") == metrics  # nothing stored
        assert not report["prior_changed"]


def test_force_makes_the_worse_metric_the_prior(database, monkeypatch, capsys):
    monkeypatch.setattr(retraining, "_make_metric", lambda kind: FarthestMetric())
    with Store.open(database, create=False) as store:
        old = store.prior_metric_id()
    code, out, err = run(capsys, "retrain", "--force", "--json", "--db", str(database))
    assert code == 0, err
    report = json.loads(out)
    assert report["kept"] == "new" and report["forced"]
    assert report["knn_success"]["after"] < report["knn_success"]["before"]
    with Store.open(database, create=False) as store:
        assert store.prior_metric_id() == report["prior"]["id"] != old
        assert [m.id for m in store.prior_history()] == [old, report["prior"]["id"]]


def _load(blob: bytes) -> StandInMetric:
    metric = load_standin(blob)
    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        kind = json.loads(bytes(data["header"]).decode())["kind"]
    return FarthestMetric(metric.fitted_on) if kind == "farthest" else metric


def test_a_better_metric_replaces_the_prior_and_counts_only_what_it_trained_on(
    database, monkeypatch
):
    monkeypatch.setattr(teachbot.store.database, "_load_metric", _load)
    with Store.open(database, create=False) as store:
        old = store.prior_metric_id()
        # make the current prior bad, so that the new (Euclidean) one is better
        store.add_metric(FarthestMetric(16), prior=True, training={"scenes": 16, "labels": 16})
        bad = store.prior_metric_id()
        report = retrain(store, "lmnn", seed=1)
        assert bad != old and report["kept"] == "new"
        assert report["knn_success"]["after"] > report["knn_success"]["before"]
        assert store.prior_metric_id() == report["prior"]["id"] not in (old, bad)
        trained = report["trained_on"]
        # D: 16 base scenes + 2 demos of the finished session (not the open session's demo)
        assert report["database"] == {"scenes": 18, "labelled_scenes": 18}
        assert report["split"] == {"seed": 1, "train": 14, "test": 4, "k": 5}
        # chosen on 14 / 4, then fitted on all 18 labelled scenes
        assert trained["scenes"] == 18 == store.metric(report["prior"]["id"]).fitted_on
        assert trained["labels"] == trained["grouped_scenes"] + trained["pairs"]
        assert trained["groups"] == 2
        # the open session's answer (demo "open-0" with a base scene) is never counted
        assert set(trained["pairs_by_source"]) <= {"teacher", "implied"}
        assert sum(trained["pairs_by_source"].values()) == trained["pairs"]
        assert report["grew"] == {"scenes": 2, "labels": trained["labels"] - 16}


def test_descriptors_read_again_and_grown_match_a_fresh_read(tmp_path):
    from teachbot.store import database as database_module

    store, ids = make_store(tmp_path / "d.sqlite", np.arange(3000.0), ["a"] * 3000)
    with store:
        first = store.descriptors(ids)
        assert len(ids) > database_module._FEW  # the whole-matrix memo is in play
        new_id = store.add_scene(block_scene("late", 0.5), relation="a")
        store.put_descriptors([new_id], line_descriptors([7.5]))
        grown = store.descriptors([*ids, new_id])
        reordered = store.descriptors(ids[::-1])
    with Store.open(tmp_path / "d.sqlite", create=False) as fresh:
        np.testing.assert_array_equal(first, fresh.descriptors(ids))
        np.testing.assert_array_equal(grown, fresh.descriptors([*ids, new_id]))
        np.testing.assert_array_equal(reordered, fresh.descriptors(ids[::-1]))
    assert grown[-1, 0] == 7.5


def test_retrain_onto_another_descriptor_scores_each_prior_on_its_own(database, capsys):
    """--preset: the new prior learns on the scenes' iros2017-oriented descriptors (57
    values, computed from their geometry), the old one is scored on its own; sessions
    started afterwards describe their demos with the new prior's preset."""
    code, out, err = run(
        capsys,
        "retrain",
        "--force",
        "--preset",
        "iros2017-oriented",
        "--json",
        "--db",
        str(database),
    )
    assert code == 0, err
    report = json.loads(out)
    assert report["previous_prior"]["preset"] == "iros2017"
    assert report["prior"]["preset"] == "iros2017-oriented" and report["prior_changed"]
    assert "describing 18 labelled scenes with the iros2017-oriented descriptor" in err
    with Store.open(database, create=False) as store:
        prior_id = store.prior_metric_id()
        assert store.metric_info(prior_id).preset == "iros2017-oriented"
        # the 1-D stand-in descriptors stay under iros2017; the new ones come from geometry
        ids = store.scene_ids(in_database=True)
        assert store.descriptors(ids, "iros2017").shape == (18, 3)
        assert store.descriptors(ids, "iros2017-oriented").shape == (18, 57)
        session = TeachingSession.start(store, "later", "bo", [block_scene("later-0", 0.3)], 4)
        assert session.preset == "iros2017-oriented"
        assert store.descriptors(session.demo_ids, session.preset).shape == (1, 57)


def test_retrain_with_an_unknown_preset_leaves_the_database_alone(database, capsys):
    with Store.open(database, create=False) as store:
        metrics = store.count("metrics")
        with pytest.raises(InputError, match="unknown descriptor preset 'nope'"):
            retrain(store, "lmnn", preset="nope")
        assert store.count("metrics") == metrics
    code, _, err = run(capsys, "retrain", "--preset", "nope", "--db", str(database))
    assert code == 2 and "nope" in err
