"""`teachbot eval interactive` and the oracle's feedback of `eval generalize --feedback`."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.cli import main
from teachbot.errors import InputError
from teachbot.evaluation.feedback import base_kind, oracle_feedback, variant_name
from teachbot.evaluation.generalize import feedback_gain
from teachbot.evaluation.interactive import InteractiveOptions, judge, run_interactive
from teachbot.geometry import load_model
from teachbot.imitation import loss_of_descriptors
from teachbot.store import Store
from teachbot.teaching import TeachingSession
from tests.interactive.conftest import RELATION


def test_judge_follows_the_relation_check(setup):
    reference, obj = load_model(setup.reference), load_model(setup.object)
    tilts = [scene.object_tilt() for scene in setup.demos]
    right = [judge(RELATION, reference, obj, setup.poses[i], tilts) for i in range(15)]
    wrong = [
        judge(RELATION, reference, obj, setup.poses[i], tilts)
        for i in np.flatnonzero(~setup.correct)[:15]
    ]
    assert set(wrong) == {0.0}
    correct = [r for r, ok in zip(right, setup.correct[:15], strict=True) if ok]
    assert correct and set(correct) <= {0.5, 1.0} and 1.0 in correct


def test_run_interactive_reports_table_ii(setup):
    from teachbot.datasets import default_dataset

    options = InteractiveOptions(
        methods=("euclidean", "chi2"),
        orders=2,
        demos=2,
        relations=("lying_on_top",),
    )
    result = run_interactive(options, dataset=default_dataset(0))
    payload = result.to_json()
    assert payload["judge"] == "geometric" and payload["relations"] == 1
    assert payload["orders"] == 2
    assert [m["name"] for m in payload["methods"]] == ["Euclidean", "Chi2"]
    for row in payload["methods"]:
        scores = [p.score for p in result.placements if p.method == row["kind"]]
        assert row["n"] == len(scores) == 2 and set(scores) <= {0.0, 0.5, 1.0}
        assert row["mean"] == pytest.approx(np.mean(scores), abs=1e-4)
        assert row["sem"] == pytest.approx(np.std(scores, ddof=1) / np.sqrt(2), abs=1e-4)


@pytest.mark.parametrize(
    "options",
    [
        {"orders": 0},
        {"orders": 101},
        {"methods": ("nope",)},
        {"methods": ()},
        {"grid_step": 1.0},
        {"relations": ("on_top",)},
    ],
)
def test_interactive_options_are_bounded(options):
    with pytest.raises(InputError):
        InteractiveOptions(**options)


def test_eval_interactive_bad_input_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["eval", "interactive", "--orders", "0"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "orders" in err


def test_oracle_feedback_scores_the_best_candidate(setup, database):
    with Store.open(database, create=False) as store:
        session = TeachingSession.start(
            store, RELATION, "oracle", setup.demos, descriptors=setup.demo_X
        )
        while (query := session.current) is not None:
            session.answer(query.scene.relation == RELATION)
        decision = session.decide()
        losses = loss_of_descriptors(setup.demo_X, decision.metric, setup.candidate_X)
        good = oracle_feedback(
            session,
            decision.metric_id,
            setup.reference,
            setup.object,
            setup.poses,
            losses,
            setup.correct,
        )
        best = int(np.argmin(losses))
        assert good == bool(setup.correct[best])
        result = store.results(session.id)[-1]
        assert result["score"] == (1.0 if good else 0.0)
        assert np.allclose(result["pose"]["translation"], setup.poses[best].translation)
        ys = store.query(
            "SELECT y FROM labels WHERE session_id = ? AND ? IN (scene_a, scene_b)",
            (session.id, result["scene_id"]),
        )
        assert sorted(y for (y,) in ys) == [int(good)] * len(setup.demos)


def test_feedback_variants_and_gain():
    assert variant_name("lmnn", True) == "lmnn+feedback" and variant_name("lmnn", False) == "lmnn"
    assert base_kind("lmnn+feedback") == "lmnn"
    payload = {"metrics": {"lmnn": {"map": [0.5, 0.6]}, "lmnn+feedback": {"map": [0.5, 0.7]}}}
    assert feedback_gain(payload) == {"lmnn": [0.0, 0.1]}
