"""A failure in the middle of a step leaves the session as it was before the step."""

from __future__ import annotations

import numpy as np
import pytest
from standin import block_scene, line_descriptors, make_store, run_main

from teachbot.store import Store
from teachbot.teaching import TeachingSession


@pytest.fixture
def answered(db_location):
    store, _ = make_store(db_location, np.arange(20.0), ["a"] * 10 + ["b"] * 10)
    session = TeachingSession.start(
        store,
        "new",
        "ada",
        [block_scene("d0"), block_scene("d1")],
        4,
        descriptors=line_descriptors([3.3, 7.7]),
    )
    for yes in [True, False, True, False, False, False, True, False]:
        session.answer(yes)
    yield store, session
    store.close()


def test_crash_while_finishing_rolls_back(answered, monkeypatch):
    store, session = answered
    session.decide()
    labels_before = store.count("labels")
    real = Store.add_labels

    def failing(self, triples, source, session_id=None):
        if source == "implied":
            raise OSError("disk full")
        return real(self, triples, source, session_id)

    monkeypatch.setattr(Store, "add_labels", failing)
    with pytest.raises(OSError):
        session.finish()
    assert store.count("labels") == labels_before  # not even the demo-demo label
    resumed = TeachingSession.resume(store, session.id)
    assert resumed.state == "decided"
    assert not set(resumed.demo_ids) & set(store.scene_ids())
    monkeypatch.setattr(Store, "add_labels", real)
    summary = resumed.finish()
    assert resumed.state == "finished" and summary.labels["implied"] > 0


def test_crash_while_learning_the_local_metric(answered, monkeypatch):
    store, session = answered

    def failing(*args, **kwargs):
        raise OSError("killed while storing the local metric")

    with monkeypatch.context() as patch:
        patch.setattr(Store, "add_metric", failing)
        with pytest.raises(OSError):
            session.decide()
    resumed = TeachingSession.resume(store, session.id)
    assert resumed.state == "asking" and resumed.finished_asking
    assert not resumed.decide().use_prior


def test_unknown_session_is_one_clear_error(answered, capsys):
    store, _ = answered
    code, out, err = run_main(capsys, "sessions", "show", "99", "--db", str(store.path))
    assert code == 2 and out == "" and err.strip() == "error: no session with id 99"
