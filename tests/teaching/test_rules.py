"""The rules of paper §6.1 / DESIGN.md §6, through the TeachingSession state machine."""

from __future__ import annotations

import numpy as np
import pytest
from standin import block_scene, line_descriptors, make_store

from teachbot.errors import InputError
from teachbot.store import Store
from teachbot.teaching import (
    SKIPPED,
    TeachingSession,
    implied_labels,
    keeps_prior,
    local_similarity,
    round_robin,
)

# 20 scenes of D on a line at 0, 1, ..., 19, two relations.
POSITIONS = np.arange(20.0)
RELATIONS = ["left"] * 10 + ["right"] * 10


@pytest.fixture
def store(db_location):
    store, _ = make_store(db_location, POSITIONS, RELATIONS)
    yield store
    store.close()


def start(store, demo_positions, neighbours=8):
    demos = [block_scene(f"demo{i}", 0.5) for i in range(len(demo_positions))]
    return TeachingSession.start(
        store, "new", "ada", demos, neighbours, descriptors=line_descriptors(demo_positions)
    )


def positions_of(store, scene_ids):
    return store.descriptors(scene_ids)[:, 0].tolist()


def test_union_of_neighbours_is_asked_once_round_robin_by_rank(store):
    # demo at 4.1: neighbours 4,5,3,6,2,7,1,8; demo at 6.1: 6,7,5,8,4,9,3,10 (union: 1..10)
    session = start(store, [4.1, 6.1], neighbours=8)
    asked = positions_of(store, [q.scene_id for q in session.queries])
    assert sorted(asked) == [float(p) for p in range(1, 11)]
    assert len(asked) == len(set(asked))
    # rank 0 of each demo first, then rank 1, ...; a scene already asked is not asked again
    assert asked[:4] == [4.0, 6.0, 5.0, 7.0]
    assert [(q.demo_index, q.rank) for q in session.queries[:4]] == [(0, 0), (1, 0), (0, 1), (1, 1)]
    assert [q.index for q in session.queries] == list(range(10))


def test_round_robin_helper():
    ids = np.array([[1, 2, 3], [2, 4, 1]])
    order = round_robin(ids, np.zeros((2, 3)))
    assert [(d, s, r) for d, s, r, _ in order] == [(0, 1, 0), (1, 2, 0), (1, 4, 1), (0, 3, 2)]


def test_eps_nn_is_yes_over_answered_and_skips_do_not_count(store):
    session = start(store, [4.1])
    assert session.eps_nn is None and session.current.index == 0
    for yes in (True, True, False):
        session.answer(yes)
    session.skip()
    assert session.counts == {"yes": 2, "no": 1, "skipped": 1, "unanswered": 4, "total": 8}
    assert session.eps_nn == pytest.approx(2 / 3)
    assert session.queries[3].answer is SKIPPED
    assert session.current.index == 4


@pytest.mark.parametrize(
    ("yes", "answered", "prior"),
    [
        (77, 100, True),
        (76, 100, False),
        (100, 100, True),
        (0, 5, False),
        (7, 9, True),  # 0.777… ≥ 0.77
        (10, 13, False),  # 0.7692… < 0.77
    ],
)
def test_threshold_is_exact(yes, answered, prior):
    assert keeps_prior(yes, answered) is prior


def answer_all(session, answers):
    for yes in answers:
        session.answer(yes)


def test_exactly_77_percent_keeps_the_prior(db_location):
    # One demo, Q = 100 neighbours: 77 yes and 23 no is ε_NN = 0.77 exactly.
    store, _ = make_store(db_location, np.arange(120.0), ["r"] * 120)
    with store:
        session = start(store, [0.0], neighbours=100)
        answer_all(session, [True] * 77 + [False] * 23)
        decision = session.decide()
        assert decision.use_prior and decision.eps_nn == pytest.approx(0.77)
        assert decision.metric_id == store.prior_metric_id()
        assert session.state == "decided"


def test_below_77_percent_learns_a_local_metric_on_d_star(db_location):
    store, _ = make_store(db_location, np.arange(120.0), ["r"] * 120)
    with store:
        session = start(store, [0.0], neighbours=100)
        answer_all(session, [True] * 76 + [False] * 23)
        session.skip()  # D* leaves skipped scenes out
        decision = session.decide()
        assert not decision.use_prior and decision.eps_nn == pytest.approx(76 / 99)
        assert decision.metric_id != store.prior_metric_id()
        assert decision.metric.fitted_on == 1 + 99
        assert not store.metric_info(decision.metric_id).is_prior


def test_local_similarity_fill_in_table():
    # two demos, neighbours answered yes, no, no
    Y = local_similarity(2, [True, False, False])
    expected = np.array(
        [
            # d0 d1 y  n  n
            [1, 1, 1, 0, 0],  # d0
            [1, 1, 1, 0, 0],  # d1
            [1, 1, 1, 0, 0],  # yes:       yes,yes → 1; yes,no → 0
            [0, 0, 0, 1, 1],  # no:        no,no → 1 (local problem only)
            [0, 0, 0, 1, 1],
        ],
        dtype=float,
    )
    np.testing.assert_array_equal(Y, expected)


def test_local_metric_sees_the_full_y_star(store):
    session = start(store, [4.1, 6.1])
    answers = [True, False] * 5
    answer_all(session, answers)
    session.decide()
    ids, _, Y = session.local_problem()
    assert ids[:2] == session.demo_ids and len(ids) == 12
    np.testing.assert_array_equal(Y, local_similarity(2, answers))
    assert not np.isnan(Y).any()


def test_implied_labels_never_no_no():
    labels = implied_labels({10: True, 11: True, 12: False, 13: False})
    assert sorted(labels) == [(10, 11, 1), (10, 12, 0), (10, 13, 0), (11, 12, 0), (11, 13, 0)]


def test_finish_grows_y_by_answers_and_valid_implications_only(store):
    session = start(store, [4.1, 6.1])
    answers = [True, True, False, False, True, False, True, False, False, True]
    answer_all(session, answers)
    session.skip  # noqa: B018 - nothing to skip: all answered
    before = set(store.scene_ids())
    summary = session.finish()
    assert session.state == "finished"
    demos = session.demo_ids
    assert set(store.scene_ids()) == before | set(demos)
    assert store.scene_relations(demos) == ["new", "new"]

    rows = store.query(
        "SELECT scene_a, scene_b, y, source FROM labels WHERE session_id = ?", (session.id,)
    )
    got = {(a, b): (y, source) for a, b, y, source in rows}
    assert len(got) == len(rows)
    by_scene = {q.scene_id: q.answer for q in session.queries}
    assert got[tuple(sorted(demos))] == (1, "teacher")
    for scene_id, yes in by_scene.items():
        for demo in demos:  # the answer for a neighbour applies to every demo
            assert got[tuple(sorted((demo, scene_id)))] == (int(yes), "teacher")
    neighbours = sorted(by_scene)
    for i, j in enumerate(neighbours):
        for k in neighbours[i + 1 :]:
            yj, yk = by_scene[j], by_scene[k]
            if yj or yk:
                assert got[(j, k)] == (int(yj and yk), "implied")
            else:
                assert (j, k) not in got  # never no/no → 1
    yes_count = sum(answers)
    no_count = len(answers) - yes_count
    assert summary.labels == {
        "teacher": 1 + 2 * len(answers),
        "implied": yes_count * (yes_count - 1) // 2 + yes_count * no_count,
    }
    # the global Y: the teacher's label between two no-neighbours is not there; the dataset's is
    Y = store.similarity(store.scene_ids())
    assert Y[store.scene_ids().index(demos[0]), store.scene_ids().index(demos[1])] == 1


def test_undo_restores_what_was_there(store):
    session = start(store, [4.1])
    assert session.undo() is None
    session.answer(True)
    session.answer(False)
    restored = session.undo()
    assert restored.index == 1 and restored.answer is None
    assert session.current.index == 1
    demo, second = session.demo_ids[0], session.queries[1].scene_id
    assert not store.query(
        "SELECT 1 FROM labels WHERE scene_a = ? AND scene_b = ?", tuple(sorted((demo, second)))
    )
    # changing an earlier answer, then undoing the change
    session.answer(False, index=0)
    assert session.queries[0].answer is False
    session.undo()
    assert session.queries[0].answer is True
    first = session.queries[0].scene_id
    assert store.query(
        "SELECT y FROM labels WHERE scene_a = ? AND scene_b = ?", tuple(sorted((demo, first)))
    ) == [(1,)]
    # undoing a skip
    session.skip()
    assert session.queries[1].answer is SKIPPED
    session.undo()
    assert session.queries[1].answer is None and session.current.index == 1


def test_skipped_query_can_be_answered_later(store):
    session = start(store, [4.1])
    session.skip()
    answer_all(session, [True] * 7)
    assert session.finished_asking and session.eps_nn == 1.0
    session.answer(False, index=0)
    assert session.eps_nn == pytest.approx(7 / 8)


def test_decide_needs_every_query_answered_or_skipped(store):
    session = start(store, [4.1])
    session.answer(True)
    with pytest.raises(InputError, match="unanswered"):
        session.decide()
    for _ in range(7):
        session.skip()
    assert session.decide().use_prior


def test_all_skipped_cannot_decide(store):
    session = start(store, [4.1])
    for _ in range(8):
        session.skip()
    with pytest.raises(InputError, match="undefined"):
        session.decide()


def test_changing_an_answer_after_the_decision_reopens_asking(store):
    session = start(store, [4.1])
    answer_all(session, [True] * 8)
    assert session.decide().use_prior
    session.answer(False, index=3)
    assert session.state == "asking" and session.decision is None
    for index in range(4):
        session.answer(False, index=index)
    assert not session.decide().use_prior


def test_resume_from_another_connection(store):
    session = start(store, [4.1])
    answer_all(session, [True, False, True])
    with Store.open(store.path, create=False) as other:
        resumed = TeachingSession.resume(other, session.id)
        assert [q.answer for q in resumed.queries[:4]] == [True, False, True, None]
        assert resumed.current.index == 3
        assert resumed.demo_ids == session.demo_ids
        np.testing.assert_array_equal(resumed.demo_descriptors(), line_descriptors([4.1]))


def test_finished_session_is_read_only(store):
    session = start(store, [4.1])
    answer_all(session, [True] * 8)
    session.finish()
    for action in (lambda: session.answer(True, 0), session.undo, session.skip):
        with pytest.raises(InputError, match="finished"):
            action()
    assert session.decide().use_prior  # the saved decision


def test_unfinished_demos_are_not_in_d(store):
    session = start(store, [4.1])
    assert not set(session.demo_ids) & set(store.scene_ids())
    second = start(store, [4.1])
    assert not {q.scene_id for q in second.queries} & set(session.demo_ids)


def test_start_validates_input(store):
    with pytest.raises(InputError):
        TeachingSession.start(
            store, "", "ada", [block_scene("d")], descriptors=line_descriptors([1.0])
        )
    with pytest.raises(InputError):
        TeachingSession.start(store, "r", "ada", [], descriptors=line_descriptors([]))
    with pytest.raises(InputError):
        start(store, [4.1], neighbours=0)


def test_score_and_results(store):
    session = start(store, [4.1])
    answer_all(session, [True] * 8)
    session.decide()
    with pytest.raises(InputError):
        session.score(1)  # nothing placed yet
