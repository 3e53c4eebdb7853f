"""Scored placements become scenes with labels (issue 16, part 1)."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.imitation import loss_of_descriptors
from teachbot.placements import (
    GOOD,
    HALF,
    WRONG,
    delete_session_placements,
    placement_answers,
    weigh_placements,
)
from teachbot.store import Store
from teachbot.store.merging import import_database
from teachbot.store.retraining import retrain
from teachbot.store.review import session_report
from teachbot.teaching import TeachingSession
from tests.interactive.conftest import RELATION


def _session(store, setup) -> TeachingSession:
    session = TeachingSession.start(
        store, RELATION, "oracle", setup.demos, descriptors=setup.demo_X
    )
    while (query := session.current) is not None:
        session.answer(query.scene.relation == RELATION)
    session.decide()
    return session


def _rank(metric, setup, index: int) -> int:
    """How many candidates the metric ranks before candidate ``index`` for the demos."""
    losses = loss_of_descriptors(setup.demo_X, metric, setup.candidate_X)
    return int((losses < losses[index]).sum())


def _hard_negative(metric, setup) -> int:
    """The wrong candidate the metric ranks first."""
    losses = loss_of_descriptors(setup.demo_X, metric, setup.candidate_X)
    losses = np.where(setup.correct, np.inf, losses)
    return int(np.argmin(losses))


def _place(session, setup, index: int, score: float) -> int:
    metric_id, _ = session.placement_metric()
    session.record_placement(
        setup.reference, setup.object, setup.poses[index], 0.0, True, metric_id
    )
    session.score(score)
    return session.store.results(session.id)[-1]["id"]


def _placement_labels(store, session_id):
    return store.query(
        "SELECT l.scene_a, l.scene_b, l.y FROM labels l JOIN scenes s"
        " ON s.id IN (l.scene_a, l.scene_b) WHERE s.source = 'placement' AND l.session_id = ?",
        (session_id,),
    )


@pytest.mark.parametrize(
    "method, weigh",
    [("gb-lmnn", None), ("lmnn", weigh_placements)],
    ids=["gb-lmnn", "lmnn-as-teachbot-retrain"],
)
def test_wrong_placement_adds_y0_labels_and_retrain_ranks_that_pose_lower(
    setup, tmp_path, method, weigh
):
    """Must show 1: wrong → y = 0 to every demo; a retrain then ranks that pose lower for the
    same demos than before, and lower than after the same session scored half (no label).

    Retrained as GB-LMNN, whose trees can move one region of descriptor space, and as
    `teachbot retrain` does with the default prior's kind: LMNN with the placement's labels
    weighted (`weigh_placements`); unweighted, a linear map fitted afresh on the whole
    database hardly moves for five labels.
    """
    import shutil

    ranks = {}
    for score in (WRONG, HALF):
        path = tmp_path / f"{score}.sqlite"
        shutil.copyfile(setup.template, path)
        with Store.open(path, create=False) as store:
            _, prior = store.prior_metric()
            index = _hard_negative(prior, setup)
            before = _rank(prior, setup, index)
            session = _session(store, setup)
            _place(session, setup, index, score)
            (placed,) = store.query(
                "SELECT id FROM scenes WHERE source = 'placement' AND session_id = ?",
                (session.id,),
            )
            labels = _placement_labels(store, session.id)
            if score == WRONG:
                assert sorted((min(a, b), max(a, b), y) for a, b, y in labels) == sorted(
                    (min(placed[0], d), max(placed[0], d), 0) for d in session.demo_ids
                )
            else:
                assert labels == []  # half: stored, no label
            session.finish()
            assert placed[0] in store.scene_ids(in_database=True)
            retrain(store, method, force=True, weigh=weigh)
            _, after = store.prior_metric()
            ranks[score] = (before, _rank(after, setup, index))
    before, after_wrong = ranks[WRONG]
    _, after_half = ranks[HALF]
    print(f"rank of the wrong pose: before {before}, after wrong {after_wrong}, half {after_half}")
    assert after_wrong > before
    assert after_wrong > after_half


def test_good_and_half_scores_and_rescoring(setup, database):
    with Store.open(database, create=False) as store:
        session = _session(store, setup)
        good = int(np.flatnonzero(setup.correct)[0])
        _place(session, setup, good, GOOD)
        scene_id = store.results(session.id)[-1]["scene_id"]
        assert scene_id is not None
        assert store.scene(scene_id).relation == RELATION
        assert {y for _, _, y in _placement_labels(store, session.id)} == {1}
        assert len(_placement_labels(store, session.id)) == len(session.demo_ids)
        assert placement_answers(store, session.id) == [(scene_id, True)]
        session.score(HALF)  # rescoring replaces the labels
        assert _placement_labels(store, session.id) == []
        assert store.scene(scene_id).relation is None
        assert placement_answers(store, session.id) == []
        session.score(WRONG)
        assert {y for _, _, y in _placement_labels(store, session.id)} == {0}
        report = session_report(store, session.id)
        assert report["placements"] == [
            {
                "result_id": report["results"][-1]["id"],
                "scene_id": scene_id,
                "score": 0.0,
                "labels": {"y=0": len(session.demo_ids)},
            }
        ]


def test_placing_again_after_a_wrong_score_pushes_the_search_away(setup, database):
    with Store.open(database, create=False) as store:
        session = _session(store, setup)
        first_id, first = session.placement_metric()
        assert first_id == session.decision.metric_id
        index = _hard_negative(first, setup)
        before = _rank(first, setup, index)
        _place(session, setup, index, WRONG)
        again_id, again = session.placement_metric()
        assert again_id != first_id
        ids, _, Y = session.local_problem()
        placed = placement_answers(store, session.id)[0][0]
        assert ids[-1] == placed and (Y[-1, : len(session.demo_ids)] == 0).all()
        # The re-learned metric puts the wrong pose farther from the demos, and farther
        # behind the best candidate (how far: the README; the placement's pairs weigh
        # `PLACEMENT_WEIGHT`, the next test checks).
        first_losses = loss_of_descriptors(setup.demo_X, first, setup.candidate_X)
        again_losses = loss_of_descriptors(setup.demo_X, again, setup.candidate_X)
        assert again_losses[index] > first_losses[index]
        assert again_losses[index] - again_losses.min() > first_losses[index] - first_losses.min()
        assert _rank(again, setup, index) >= before
        assert session.placement_metric()[0] == again_id  # learned once, then reused


def test_the_local_metric_weighs_a_scored_placement_as_a_retrain_does(setup, database, monkeypatch):
    import teachbot.teaching as teaching
    from teachbot.placements import PLACEMENT_WEIGHT

    fitted = []
    real = teaching._fit_local_metric

    def recording(prior, X, Y):
        fitted.append(Y)
        return real(prior, X, Y)

    monkeypatch.setattr(teaching, "_fit_local_metric", recording)
    with Store.open(database, create=False) as store:
        session = _session(store, setup)
        _, first = session.placement_metric()
        _place(session, setup, _hard_negative(first, setup), WRONG)
        session.placement_metric()
    labels = fitted[-1]
    last = labels.n - 1  # the placement comes last in D*
    on_it = (labels.a == last) | (labels.b == last)
    assert on_it.any() and np.all(labels.w[on_it] == PLACEMENT_WEIGHT)
    assert np.all(labels.w[~on_it] == 1.0)


def test_import_carries_placements_and_they_delete_by_session(setup, database, tmp_path):
    import shutil

    with Store.open(database, create=False) as store:
        session = _session(store, setup)
        _place(session, setup, _hard_negative(session.decision.metric, setup), WRONG)
        session.finish()
        labels = len(_placement_labels(store, session.id))
    here = tmp_path / "here.sqlite"
    shutil.copyfile(setup.template, here)
    with Store.open(here, create=False) as store:
        import_database(store, database)
        (sid,) = store.session_ids()
        (scene_id,) = store.query("SELECT scene_id FROM results WHERE session_id = ?", (sid,))[0]
        assert scene_id is not None and store.scene(scene_id).source == "placement"
        assert len(_placement_labels(store, sid)) == labels == len(setup.demos)
        assert placement_answers(store, sid) == [(scene_id, False)]
        assert delete_session_placements(store, sid) == 1
        assert _placement_labels(store, sid) == []
        assert store.query("SELECT scene_id FROM results WHERE session_id = ?", (sid,)) == [(None,)]
        with pytest.raises(Exception, match="no scene"):
            store.scene(scene_id)


def test_a_placement_is_labelled_against_the_yes_neighbours_too_and_weighs_more(setup, database):
    """A second session of the relation is asked about some of the first one's demos (yes);
    its wrong placement is labelled y = 0 to its demos, to those neighbours and to the first
    session's other demos (scenes of D with the relation), and a fit reads these labels with
    `PLACEMENT_WEIGHT` (every other pair weighs 1)."""
    from teachbot.placements import PLACEMENT_WEIGHT, weigh_placements

    with Store.open(database, create=False) as store:
        first = TeachingSession.start(
            store, RELATION, "oracle", setup.demos[:3], descriptors=setup.demo_X[:3]
        )
        while (query := first.current) is not None:
            first.answer(query.scene.relation == RELATION)
        first.decide()
        first.finish()
        second = TeachingSession.start(
            store, RELATION, "oracle", setup.demos[3:], descriptors=setup.demo_X[3:]
        )
        yes = []
        while (query := second.current) is not None:
            second.answer(query.scene.relation == RELATION)
            if query.scene.relation == RELATION:
                yes.append(query.scene_id)
        second.decide()
        assert yes and set(yes) <= set(first.demo_ids)
        _place(second, setup, _hard_negative(second.decision.metric, setup), WRONG)
        (placed,) = placement_answers(store, second.id)[0][:1]
        labels = _placement_labels(store, second.id)
        partners = {a if b == placed else b for a, b, _ in labels}
        assert partners == set(second.demo_ids) | set(first.demo_ids)
        assert {y for _, _, y in labels} == {0}
        second.finish()
        ids = store.scene_ids(in_database=True)
        weighted = weigh_placements(store, ids, store.labels(ids))
        at = ids.index(placed)
        others = [ids.index(d) for d in second.demo_ids + first.demo_ids]
        np.testing.assert_array_equal(
            weighted.pair_weights([at] * len(others), others), PLACEMENT_WEIGHT
        )
        demos = [ids.index(d) for d in second.demo_ids]
        np.testing.assert_array_equal(weighted.pair_weights(demos[:1], demos[1:]), 1.0)


def test_candidate_losses_min_is_paper_eq2_and_mean_the_mean_distance(setup, database):
    from teachbot.errors import InputError
    from teachbot.evaluation.generalize import GeneralizeOptions, candidate_losses

    with Store.open(database, create=False) as store:
        _, prior = store.prior_metric()
    D = prior.pairwise(setup.candidate_X, setup.demo_X)
    np.testing.assert_allclose(
        candidate_losses(setup.demo_X, prior, setup.candidate_X, "min"),
        loss_of_descriptors(setup.demo_X, prior, setup.candidate_X),
    )
    np.testing.assert_allclose(
        candidate_losses(setup.demo_X, prior, setup.candidate_X, "mean"), D.mean(axis=1)
    )
    with pytest.raises(InputError):
        GeneralizeOptions(loss="median")
