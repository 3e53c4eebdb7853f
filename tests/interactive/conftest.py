"""A small real database (120 base scenes, LMNN prior) and one held-out relation's demos and
candidate poses between two new objects, shared by the feedback and study tests."""

from __future__ import annotations

import shutil
from dataclasses import dataclass

import numpy as np
import pytest

from teachbot.geometry import Pose

RELATION = "lying_on_top"
PER_RELATION = 20


@dataclass
class Setup:
    template: object  # path of the database to copy
    demos: list  # Scene
    demo_X: np.ndarray
    reference: str
    object: str
    poses: list[Pose]
    candidate_X: np.ndarray
    correct: np.ndarray


@pytest.fixture(scope="session")
def setup(tmp_path_factory) -> Setup:
    from teachbot.datasets import BASE_RELATIONS, default_dataset
    from teachbot.evaluation.generalize import choose_new_objects
    from teachbot.geometry import load_model
    from teachbot.imitation import describe_poses_of
    from teachbot.store import Store
    from teachbot.store.building import fit_prior, populate, relation_similarity

    dataset = default_dataset(0)
    X = np.asarray(dataset.descriptors("iros2017"), dtype=float)
    base = []
    for relation in BASE_RELATIONS:
        index = [
            i
            for i, s in enumerate(dataset.scenes)
            if not dataset.held_out[i] and s.relation == relation
        ]
        base += index[:PER_RELATION]
    scenes = [dataset.scenes[i] for i in base]
    prior = fit_prior(X[base], relation_similarity([s.relation for s in scenes]))
    path = tmp_path_factory.mktemp("feedback") / "small.sqlite"
    with Store.create_empty(path) as store:
        populate(store, scenes, X[base], prior)
    held = [
        i for i, s in enumerate(dataset.scenes) if dataset.held_out[i] and s.relation == RELATION
    ][:5]
    demos = [dataset.scenes[i] for i in held]
    reference, obj, candidates = choose_new_objects(RELATION, demos)
    poses = [pose for pose, _ in candidates]
    candidate_X = describe_poses_of(load_model(reference), load_model(obj), poses)
    return Setup(
        path,
        demos,
        X[held],
        reference,
        obj,
        poses,
        candidate_X,
        np.array([ok for _, ok in candidates]),
    )


@pytest.fixture
def database(setup, tmp_path):
    """A private copy of the small database."""
    path = tmp_path / "teachbot.sqlite"
    shutil.copyfile(setup.template, path)
    return path
