"""The default database, a scripted session on a held-out relation, review and retraining.

The one test that builds the default database (synthetic dataset + LMNN prior) and uses the
real metrics, pose search and CLI.
"""

from __future__ import annotations

import json
import time

import pytest
from standin import run_main

from teachbot.datasets import HELD_OUT_RELATIONS, default_dataset
from teachbot.geometry import tilt_degrees
from teachbot.imitation import TILT_TOLERANCE, Grid, SearchOptions
from teachbot.store import Store
from teachbot.teaching import TeachingSession

RELATION = HELD_OUT_RELATIONS[0]


def cli(capsys, *args):
    code, out, err = run_main(capsys, *args)
    assert code == 0, err
    return json.loads(out)


@pytest.mark.real_metrics
def test_default_database_session_review_and_retrain(tmp_path, capsys):
    path = tmp_path / "sessions" / "teachbot.sqlite"
    began = time.process_time()
    with Store.open(path) as store:
        # CPU, not wall: on a loaded 2-core machine the wall time of the build says little
        build_cpu_seconds = time.process_time() - began
        assert build_cpu_seconds < 90
        prior_id = store.prior_metric_id()
        assert store.metric_info(prior_id).kind == "lmnn"
        assert len(store.scene_ids()) == 546
        assert {r for r in store.scene_relations(store.scene_ids())}.isdisjoint(HELD_OUT_RELATIONS)
        assert store.count("labels") == 0  # dataset labels are the scenes' label groups
        assert store.label_counts(store.scene_ids())["grouped_scenes"] == 546
    assert sorted(p.name for p in path.parent.iterdir()) == ["teachbot.sqlite"]  # no leftovers

    dataset = default_dataset(0)
    X = dataset.descriptors("iros2017")
    held = [
        i
        for i, scene in enumerate(dataset.scenes)
        if dataset.held_out[i] and scene.relation == RELATION
    ]
    demos = held[:3]
    with Store.open(path, create=False) as store:
        session = TeachingSession.start(
            store, RELATION, "oracle", [dataset.scenes[i] for i in demos], descriptors=X[demos]
        )
        assert 8 <= len(session.queries) <= 24
        while (query := session.current) is not None:
            session.answer(query.scene.relation == RELATION)  # the oracle
        decision = session.decide()
        # the base scenes show other relations: ε_NN = 0, a local metric is learned
        assert decision.eps_nn == 0.0 and not decision.use_prior
        assert decision.metric_id != prior_id and decision.metric.name == "lmnn"
        reference = dataset.scenes[held[3]].reference_model()
        obj = dataset.scenes[held[3]].object_model()
        options = SearchOptions(grid=Grid(step=0.05), rotations=3, match_tilt=True)
        result = session.imitate(reference, obj, options)
        assert result.poses and session.state == "placed"
        tilts = session.demo_tilts()
        assert tilts == [dataset.scenes[i].object_tilt() for i in demos]
        for candidate in result.poses:  # tilted as one of the demos' objects is
            tilt = float(tilt_degrees(candidate.pose.rotation_matrix))
            assert min(abs(tilt - t) for t in tilts) <= TILT_TOLERANCE
        session.score(0.5)
        summary = session.finish()
        queries = len(session.queries)
        assert summary.labels == {"teacher": 3 + 3 * queries}  # all no: nothing implied

    report = cli(capsys, "sessions", "show", str(session.id), "--json", "--db", str(path))
    assert report["relation"] == RELATION and report["status"] == "finished"
    assert report["eps_nn"] == 0.0 and report["decision"] == "local"
    assert report["metric"]["id"] == decision.metric_id and not report["metric"]["is_prior"]
    assert len(report["demos"]) == 3 and len(report["queries"]) == queries
    assert all(q["answer"] == "no" for q in report["queries"])
    assert report["results"][0]["score"] == 0.5 and report["score"] == 0.5
    listing = cli(capsys, "sessions", "list", "--json", "--db", str(path))
    assert listing == [
        {
            "id": session.id,
            "relation": RELATION,
            "teacher": "oracle",
            "status": "finished",
            "started": report["started"],
            "queries": queries,
            "answered": queries,
            "eps_nn": 0.0,
            "decision": "local",
        }
    ]

    retrained = cli(capsys, "retrain", "--force", "--json", "--db", str(path))
    assert retrained["previous_prior"]["id"] == prior_id and retrained["kept"] == "new"
    assert retrained["prior"]["id"] != prior_id and retrained["prior_changed"]
    # 3 demos and the placement scored half: a scene without labels (issue 16)
    assert retrained["database"] == {"scenes": 550, "labelled_scenes": 549}
    assert retrained["trained_on"]["scenes"] == 549  # the kept prior learns from all of them
    assert 0 <= retrained["knn_success"]["before"] <= 1
    assert 0 <= retrained["knn_success"]["after"] <= 1
    with Store.open(path, create=False) as store:
        assert store.prior_metric_id() == retrained["prior"]["id"]
        assert len(store.prior_history()) == 2
    print(
        f"default database built in {build_cpu_seconds:.1f} s of CPU; ε_NN {decision.eps_nn}; "
        f"5-NN success {retrained['knn_success']}"
    )
