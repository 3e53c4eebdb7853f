"""The six base relations imitated with new objects (issue 5, "must show" 1).

For each base relation: the relation's base scenes that use neither of two library objects
are the demos, and those two objects are placed by the pose search with an LMNN prior
learned on the base scenes.  Every returned pose must be collision-free (re-checked here
with python-fcl directly); the dataset's own relation checks judge whether it realises the
demonstrated relation.  The issue's target is at least 4 of 6.

The search runs as `teachbot imitate --match-tilt --require-stable --upright 4` does: only
poses that tilt the object as some demo tilted its object, settled onto their support and
kept only when they would not tip over, with the upright pass (the demos' tilts at four
yaws on a grid of half the step).  It is checked on two grids, 4 cm and 3 cm, because the
count used to depend on which poses a grid happened to hold.  The paper's search alone
ranks first poses that no demo shows (a plate tilted on a bowl's rim, a bottle lying far
from the box, a lid standing on its edge beside the drawer): the metric sees the object's
orientation only faintly.  On top (a plate on a bowl) stays out of reach: the prior ranks a
plate resting off-centre on the rim (loss 0.64-0.74), which the checks do not call "on
top", above the generator's poses of the plate centred on the bowl (0.97 at best of 15).
Counts per grid and variant:
`python benchmarks/pose_search.py --relations [--step S]` (README).
"""

from __future__ import annotations

import numpy as np
import pytest

datasets = pytest.importorskip("teachbot.datasets")


from teachbot.geometry import Pose, load_model  # noqa: E402
from teachbot.imitation import Grid, SearchOptions, search_pose  # noqa: E402
from teachbot.scene import Placement, Scene  # noqa: E402
from tests.imitation.helpers import EuclideanMetric, fcl_collide  # noqa: E402

# Coarse grids keep the six searches within the test budget.
GRID_STEPS = (0.04, 0.03)
UPRIGHT_YAWS = 4
REACHED = 4  # the issue asks for 4; see the module docstring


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


@pytest.mark.timeout(400)
@pytest.mark.parametrize("step", GRID_STEPS)
def test_six_relations_with_new_objects(dataset, lmnn_prior, step):
    X = dataset.descriptors()
    outcomes = []
    for relation, demos, ref_spec, obj_spec in relation_cases(dataset):
        reference, obj = load_model(ref_spec), load_model(obj_spec)
        result = search_pose(
            X[demos],
            lmnn_prior,
            reference,
            obj,
            SearchOptions(
                grid=Grid(step=step),
                top=1,
                upright_yaws=UPRIGHT_YAWS,
                require_support=True,
                require_stable=True,
                match_tilt=True,
            ),
            demo_tilts=[dataset.scenes[i].object_tilt() for i in demos],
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
