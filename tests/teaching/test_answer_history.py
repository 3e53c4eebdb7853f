"""Random sequences of answers, skips, changes and undos: the store always agrees with a model.

The model is a list of answers and a stack of (position, previous answer); after every step
the session's answers, ε_NN, current query and the teacher labels in the store must be what
the model says.
"""

from __future__ import annotations

import numpy as np
import pytest
from standin import block_scene, line_descriptors, make_store

from teachbot.teaching import SKIPPED, TeachingSession


def expected_labels(session, answers):
    labels = {}
    for position, answer in enumerate(answers):
        if answer is True or answer is False:
            scene = session.queries[position].scene_id
            for demo in session.demo_ids:
                labels[tuple(sorted((demo, scene)))] = int(answer)
    return labels


@pytest.mark.parametrize("seed", range(6))
def test_random_history_matches_the_model(db_location, seed):
    rng = np.random.default_rng(seed)
    store, _ = make_store(db_location, np.arange(20.0), ["a"] * 10 + ["b"] * 10)
    with store:
        demos = [block_scene("d0"), block_scene("d1")]
        session = TeachingSession.start(
            store, "new", "ada", demos, 4, descriptors=line_descriptors([3.3, 7.7])
        )
        answers = [None] * len(session.queries)
        history = []
        for _ in range(40):
            action = rng.choice(["answer", "skip", "change", "undo"], p=[0.45, 0.15, 0.2, 0.2])
            current = next((i for i, a in enumerate(answers) if a is None), None)
            if action in ("answer", "skip") and current is not None:
                value = bool(rng.integers(2)) if action == "answer" else SKIPPED
                if action == "answer":
                    session.answer(value)
                else:
                    session.skip()
                history.append((current, answers[current]))
                answers[current] = value
            elif action == "change":
                index = int(rng.integers(len(answers)))
                value = bool(rng.integers(2))
                session.answer(value, index=index)
                history.append((index, answers[index]))
                answers[index] = value
            elif action == "undo":
                restored = session.undo()
                if history:
                    index, previous = history.pop()
                    answers[index] = previous
                    assert restored.index == index
                else:
                    assert restored is None
            assert [q.answer for q in session.queries] == answers
            yes = sum(a is True for a in answers)
            answered = sum(a is True or a is False for a in answers)
            assert session.eps_nn == (yes / answered if answered else None)
            current = next((i for i, a in enumerate(answers) if a is None), None)
            assert (session.current.index if session.current else None) == current
            rows = store.query(
                "SELECT scene_a, scene_b, y FROM labels"
                " WHERE session_id = ? AND source = 'teacher'",
                (session.id,),
            )
            assert {(a, b): y for a, b, y in rows} == expected_labels(session, answers)
