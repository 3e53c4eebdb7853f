"""Scored placements and studies on both back ends (issue 16): the rows they add, their ids."""

from __future__ import annotations

from standin import line_descriptors, make_store

from teachbot.geometry import Pose
from teachbot.placements import delete_session_placements, placement_answers
from teachbot.study import Study, study_report
from teachbot.teaching import TeachingSession


def test_scored_placement_and_study_rows(new_db_location):
    from standin import block_scene

    store, _ = make_store(new_db_location("placements"), [0.0, 1.0, 2.0], ["a", "b", "a"])
    with store:
        demos = [block_scene("d0", 0.5, "new"), block_scene("d1", 0.6, "new")]
        session = TeachingSession.start(
            store, "new", "t", demos, 2, descriptors=line_descriptors([0.1, 0.2])
        )
        while session.current is not None:
            session.answer(False)
        decision = session.decide()
        pose = Pose(translation=[0.0, 0.0, 0.2])
        session.record_placement("builtin:test-block", "builtin:test-block", pose, 0.1, True, None)
        session.score(0.0)
        ((scene_id, good),) = placement_answers(store, session.id)
        assert not good and decision is not None
        ys = store.query(
            "SELECT y FROM labels WHERE session_id = ? AND (scene_a = ? OR scene_b = ?)",
            (session.id, scene_id, scene_id),
        )
        assert sorted(ys) == [(0,), (0,)]
        study = Study.create(
            store,
            session.id,
            "builtin:test-block",
            "builtin:test-block",
            {"euclidean": (pose, 0.1), "lmnn": None},
            teacher="t",
            seed=1,
        )
        study.score(1.0, True)  # the one placement found; the other was scored wrong unseen
        assert study.finished
        report = {row["kind"]: (row["mean"], row["n"]) for row in study_report(store)["methods"]}
        assert report == {"euclidean": (1.0, 1), "lmnn": (0.0, 1)}
        assert delete_session_placements(store, session.id) == 1
        assert placement_answers(store, session.id) == []
