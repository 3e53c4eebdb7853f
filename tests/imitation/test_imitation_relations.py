"""The six base relations imitated with new objects (issue 5 "must show" 1, issue 13's 3 and 5).

For each base relation: the relation's base scenes that use neither of two library objects
are the demos, and those two objects are placed by the pose search with an LMNN prior
learned on the base scenes.  Every returned pose must be collision-free (re-checked here
with python-fcl directly); the dataset's own relation checks judge whether it realises the
demonstrated relation.  Issue 13's bar is all six.  On top is a pot lid on a large bowl
(the lid 21 cm across, the bowl's opening 18.9 cm): the descriptor prefers the lid 2 cm
off-centre, where it no longer covers the opening; the demos whose objects rested over an
opening covered it, and the search keeps the poses that do (`teachbot.imitation.outline`).

The search is the default placement, `SearchOptions.placement()` (as `teachbot teach` and
`teachbot imitate` place): poses tilted as the demos tilted their objects, also resting on
what is under them (the reference's height map) and leaning on the reference, touching
what the demos' objects touched, settled and stable.  It is checked on the 4 cm grid by
default and on the 3 cm one with the slow tests (``-m slow``), because the count used to
depend on which poses a grid happened to hold.  The paper's search alone ranks first
poses no demo shows (a plate tilted on a bowl's rim, a bottle lying far from the box).
Counts per grid and variant: `python benchmarks/pose_search.py --relations [--step S]`.
"""

from __future__ import annotations

import numpy as np
import pytest

datasets = pytest.importorskip("teachbot.datasets")


from teachbot.geometry import Pose, load_model  # noqa: E402
from teachbot.imitation import Grid, SearchOptions, search_pose  # noqa: E402
from teachbot.scene import Placement, Scene  # noqa: E402
from tests.imitation.helpers import EuclideanMetric, fcl_collide  # noqa: E402

# Of the six base relations: issue 13 asks for all six.
REACHED = 6


def relation_cases(dataset):
    """Per base relation: (relation, demo indices, reference spec, object spec)."""
    from teachbot.evaluation.imitation_cases import imitation_cases

    return [(c.relation, c.demos, c.reference, c.object) for c in imitation_cases(dataset)]


@pytest.fixture(scope="module")
def dataset():
    return datasets.default_dataset()


@pytest.fixture(scope="module")
def lmnn_prior(dataset):
    from teachbot.metrics import make_metric
    from teachbot.store.building import relation_similarity

    base = [i for i, held in enumerate(dataset.held_out) if not held]
    relations = [dataset.scenes[i].relation for i in base]
    return make_metric("lmnn").fit(dataset.descriptors()[base], relation_similarity(relations))


def test_demos_never_use_the_new_objects(dataset):
    from teachbot.datasets.objects import model_family

    for relation, demos, ref, obj in relation_cases(dataset):
        assert len(demos) >= 5, relation
        new = {model_family(ref), model_family(obj)}
        for i in demos:
            scene = dataset.scenes[i]
            assert scene.relation == relation
            # families: no demo uses any instance of the new objects either
            used = {model_family(scene.reference.model), model_family(scene.object.model)}
            assert used.isdisjoint(new)


# The 4 cm grid keeps the six searches within the default run's budget (about a minute of
# CPU); the 3 cm grid runs with the slow tests.
@pytest.mark.timeout(400)
@pytest.mark.parametrize("step", [0.04, pytest.param(0.03, marks=pytest.mark.slow)])
def test_six_relations_with_new_objects(dataset, lmnn_prior, step):
    from teachbot.imitation.contact import scene_contact

    X = dataset.descriptors()
    outcomes = []
    for relation, demos, ref_spec, obj_spec in relation_cases(dataset):
        reference, obj = load_model(ref_spec), load_model(obj_spec)
        result = search_pose(
            X[demos],
            lmnn_prior,
            reference,
            obj,
            SearchOptions.placement(grid=Grid(step=step), top=1),
            demo_tilts=[dataset.scenes[i].object_tilt() for i in demos],
            demo_contacts=[scene_contact(dataset.scenes[i]) for i in demos],
        )
        assert result.poses, f"{relation}: no feasible pose"
        best = result.best
        assert not fcl_collide(reference.mesh, Pose(), obj.mesh, best.pose), relation
        assert best.pose.apply(obj.mesh.vertices)[:, 2].min() >= -1e-4, relation
        scene = Scene("imitated", Placement(ref_spec, Pose()), Placement(obj_spec, best.pose))
        outcomes.append((relation, datasets.classify_relation(scene)))
    realised = sum(got == wanted for wanted, got in outcomes)
    assert realised >= REACHED, f"{realised} of 6 relations realised: {outcomes}"


def test_euclidean_stand_in_also_returns_collision_free_poses(dataset):
    X = dataset.descriptors()
    _, demos, ref_spec, obj_spec = relation_cases(dataset)[0]
    reference, obj = load_model(ref_spec), load_model(obj_spec)
    result = search_pose(
        X[demos[:5]], EuclideanMetric(), reference, obj, SearchOptions(grid=Grid(step=0.05), top=3)
    )
    assert len(result.poses) == 3
    for candidate in result.poses:
        assert not fcl_collide(reference.mesh, Pose(), obj.mesh, candidate.pose)
    assert np.all(np.diff([c.loss for c in result.poses]) >= 0)
