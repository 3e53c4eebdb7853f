"""`teachbot eval interactive` and the oracle's feedback of `eval generalize --feedback`."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.cli import main
from teachbot.errors import InputError
from teachbot.evaluation.feedback import base_kind, oracle_feedback, variant_name
from teachbot.evaluation.generalize import feedback_gain
from teachbot.evaluation.interactive import InteractiveOptions, judge, run_interactive
from teachbot.evaluation.shared_search import SharedSearch
from teachbot.geometry import load_model
from teachbot.imitation import is_stable, loss_of_descriptors
from teachbot.imitation.result import same_pose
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
        methods=("euclidean", "lmnn"),
        orders=2,
        demos=2,
        relations=("lying_on_top",),
        workers=1,
        grid_step=0.05,
    )
    result = run_interactive(options, dataset=default_dataset(0))
    payload = result.to_json()
    assert payload["judge"] == "geometric" and payload["relations"] == 1
    assert payload["orders"] == 2
    assert [m["name"] for m in payload["methods"]] == ["Euclidean", "LMNN"]
    for row in payload["methods"]:
        scores = [p.score for p in result.placements if p.method == row["kind"]]
        assert row["n"] == len(scores) == 2 and set(scores) <= {0.0, 0.5, 1.0}
        assert row["mean"] == pytest.approx(np.mean(scores), abs=1e-4)
        assert row["sem"] == pytest.approx(np.std(scores, ddof=1) / np.sqrt(2), abs=1e-4)
    # No base scene shows a held-out relation: the oracle says no to every neighbour, so
    # each session learns a local metric (ε_NN = 0 < 77 %).
    assert all(p.eps_nn == 0.0 and not p.prior_kept for p in result.placements)
    # Each order places the objects of a scene left out of its demos, its reference as there.
    objects = payload["new_objects"]["lying_on_top"]
    assert len(objects) == 2 and all(r.startswith("builtin:") for pair in objects for r in pair)
    tilts = payload["reference_tilts"]["lying_on_top"]
    assert len(tilts) == 2 and all(0.0 <= t <= 180.0 for t in tilts)
    # The score is the judge's verdict on the pose the metric chose.
    for p in result.placements:
        assert (p.score > 0) == (p.shown == "lying_on_top")
    assert [(p["method"], p["score"]) for p in payload["placements"]] == [
        (p.method, p.score) for p in result.placements
    ]


def test_a_left_out_reference_is_placed_on_as_it_lies_in_its_scene():
    """Upright, a lying milk carton's gabled top can hold nothing lying on top; turned as in
    its scene and resting on the table, the scene's own pose of the object shows the relation."""
    from teachbot.datasets import classify_pose, default_dataset
    from teachbot.datasets.relations import reference_tilt
    from teachbot.geometry import Pose

    dataset = default_dataset(0)
    lying = [
        s
        for s, held in zip(dataset.scenes, dataset.held_out, strict=True)
        if held and s.relation == "lying_on_top" and reference_tilt(s) is not None
    ]
    assert lying
    for scene in lying[:3]:
        upright, obj = scene.reference_model(), scene.object_model()
        turned = upright.resting_turned(reference_tilt(scene))
        assert turned.mesh.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        # The reference rests on the table in its scene: its origin is as high as the lift.
        lift = turned.points[:, 2].min() - (upright.points @ reference_tilt(scene).T)[:, 2].min()
        assert lift == pytest.approx(scene.reference.pose.translation[2], abs=0.005)
        relative = scene.relative_pose()
        placed = Pose(relative.translation + np.array([0.0, 0.0, lift]), relative.rotation)
        assert classify_pose(turned, obj, placed) == "lying_on_top"
        assert classify_pose(upright, obj, relative) != "lying_on_top"
    standing = next(s for s in dataset.scenes if reference_tilt(s) is None)
    assert standing.reference.pose.translation[2] == pytest.approx(0.0, abs=0.005)


def test_shared_search_ranks_like_search_pose(setup):
    """Without settling, the shared search's best pose is the pose search's best."""
    from teachbot.imitation import Grid, SearchOptions, search_pose
    from teachbot.metrics import baseline

    reference, obj = load_model(setup.reference), load_model(setup.object)
    options = SearchOptions.paper(grid=Grid(step=0.05), top=1)
    shared = SharedSearch(reference, obj, options)
    for name in ("euclidean", "chi2"):
        metric = baseline(name)
        expected = search_pose(setup.demo_X, metric, reference, obj, options).best
        placed = shared.best(metric, setup.demo_X)
        assert np.allclose(placed.pose.translation, expected.pose.translation)
        assert np.allclose(placed.pose.rotation_matrix, expected.pose.rotation_matrix)
        assert placed.loss == pytest.approx(expected.loss, rel=1e-5)
    assert shared.count == options.search_grid(reference, obj).count * 10


@pytest.mark.parametrize("upright_yaws", [0, 2])
def test_shared_search_places_like_search_pose_with_rest_and_contact(setup, upright_yaws):
    """With settling, the rest pass (leaning, nearby) and contact matching the shared
    search's best pose is `search_pose`'s for the same options, for each of two metrics
    ranking the same shared poses."""
    from teachbot.imitation import Grid, SearchOptions, search_pose
    from teachbot.imitation.contact import scene_contact
    from teachbot.metrics import baseline

    reference, obj = load_model(setup.reference), load_model(setup.object)
    options = SearchOptions.placement(grid=Grid(step=0.05), upright_yaws=upright_yaws)
    tilts = [scene.object_tilt() for scene in setup.demos]
    contacts = [scene_contact(scene) for scene in setup.demos]
    shared = SharedSearch(reference, obj, options, tilts, demo_contacts=contacts)
    assert shared.rest is not None and len(shared.rest) > 0
    for name in ("euclidean", "chi2"):
        metric = baseline(name)
        expected = search_pose(
            setup.demo_X,
            metric,
            reference,
            obj,
            options,
            demo_tilts=tilts,
            demo_contacts=contacts,
        ).best
        placed = shared.best(metric, setup.demo_X)
        assert np.allclose(placed.pose.translation, expected.pose.translation, atol=1e-9)
        assert np.allclose(placed.pose.rotation_matrix, expected.pose.rotation_matrix)
        assert placed.loss == pytest.approx(expected.loss, rel=1e-5)


def test_shared_search_settles_each_pose_once(setup):
    from teachbot.imitation import Grid, SearchOptions
    from teachbot.imitation.contact import scene_contact
    from teachbot.metrics import baseline

    reference, obj = load_model(setup.reference), load_model(setup.object)
    options = SearchOptions.placement(match_tilt=False, grid=Grid(step=0.05), upright_yaws=2)
    contacts = [scene_contact(scene) for scene in setup.demos]
    shared = SharedSearch(
        reference,
        obj,
        options,
        demo_contacts=contacts,
        upright_tilts=(0, 90, 180),
        upright_on_grid=True,
    )
    first = shared.best(baseline("euclidean"), setup.demo_X)
    checked = shared.checked
    again = shared.best(baseline("euclidean"), setup.demo_X)
    assert shared.checked == checked and again == first  # answered from the caches
    other = shared.best(baseline("chi2"), setup.demo_X)
    assert (other.index == first.index) == same_pose(other.pose, first.pose)
    assert is_stable(reference, obj, first.pose)


@pytest.mark.parametrize(
    "options",
    [
        {"orders": 0},
        {"orders": 101},
        {"methods": ("nope",)},
        {"methods": ()},
        {"grid_step": 1.0},
        {"relations": ("on_top",)},
        {"workers": 0},
        {"demos": 30},
        {"objects": "any"},
        {"search": "nope"},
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


def test_a_run_of_some_relations_gives_them_the_full_runs_orders(tmp_path):
    from teachbot.datasets import HELD_OUT_RELATIONS, default_dataset
    from teachbot.evaluation.interactive import _jobs

    dataset = default_dataset(0)
    X = np.zeros((len(dataset.scenes), 1))

    def orders(relations):
        options = InteractiveOptions(orders=3, relations=tuple(relations))
        return {
            (job.relation, job.order): ([s.name for s in job.demos], job.reference, job.object)
            for job in _jobs(dataset, X, options, list(relations), tmp_path, {})
        }

    full = orders(HELD_OUT_RELATIONS)
    some = orders(HELD_OUT_RELATIONS[3:1:-1])  # two of them, in another order
    assert some and all(full[key] == value for key, value in some.items())
