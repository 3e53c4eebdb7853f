"""The synthetic dataset: counts, variety, collisions, support, determinism."""

from __future__ import annotations

import re
from collections import Counter

import numpy as np
import pytest

from teachbot.datasets import BASE_RELATIONS, HELD_OUT_RELATIONS, classify_relation
from teachbot.datasets.objects import HOUSEHOLD_OBJECTS, model_family
from teachbot.datasets.synthetic import (
    FIXED_OBJECTS,
    GENERALIZATION_PAIRS,
    generate_dataset,
    generate_scenes,
)
from teachbot.geometry import in_collision, load_model, min_height


def test_counts_and_names(dataset):
    assert len(dataset) == 546 + 5 * 30
    assert dataset.counts(held_out=False) == dict.fromkeys(BASE_RELATIONS, 91)
    assert dataset.counts(held_out=True) == dict.fromkeys(HELD_OUT_RELATIONS, 30)
    assert len(BASE_RELATIONS) == 6 and len(HELD_OUT_RELATIONS) == 5
    assert not set(BASE_RELATIONS) & set(HELD_OUT_RELATIONS)
    for scene, held_out in zip(dataset.scenes, dataset.held_out, strict=True):
        assert re.fullmatch(rf"{scene.relation}_\d{{4}}", scene.name)
        assert held_out == (scene.relation in HELD_OUT_RELATIONS)
        assert scene.source == "synthetic"
    assert dataset["on_top_0001"].relation == "on_top"


def test_at_least_20_object_families_in_base_scenes(dataset):
    families = {model_family(p.model) for s in dataset.base() for p in (s.reference, s.object)}
    assert len(families) >= 20 and families <= set(HOUSEHOLD_OBJECTS)


def test_scenes_rarely_share_an_identical_object(dataset):
    specs = [p.model for s in dataset for p in (s.reference, s.object)]
    assert all("@" in spec for spec in specs)  # instances of the families, not the models
    assert len(set(specs)) >= 0.95 * len(specs)
    # ... with proportions that vary: the tea boxes range from flat to tall
    teas = {spec for spec in specs if model_family(spec) == "tea_box"}
    aspects = [load_model(spec).extents[2] / load_model(spec).extents[0] for spec in teas]
    assert len(teas) >= 10 and max(aspects) > 2 * min(aspects)


def test_about_one_reference_in_four_is_not_upright(dataset):
    def upright(scene):
        return scene.reference.pose.rotation_matrix[2, 2] > np.cos(np.radians(20))

    lying = [s for s in dataset if not upright(s)]
    assert 0.18 <= len(lying) / len(dataset) <= 0.33
    assert len({s.relation for s in lying}) >= 6
    assert {s.relation for s in lying}.isdisjoint({"inside", "inside_inclined"})


def test_fixed_objects_option_keeps_the_library_models_upright():
    scenes = generate_scenes("next_to", 4, seed=2, variety=FIXED_OBJECTS)
    for scene in scenes:
        assert scene.reference.model.removeprefix("builtin:") in HOUSEHOLD_OBJECTS
        assert scene.object.model.removeprefix("builtin:") in HOUSEHOLD_OBJECTS
        assert scene.reference.pose.rotation_matrix[2, 2] == pytest.approx(1.0)


def test_every_relation_uses_several_pairs(dataset):
    for relation in BASE_RELATIONS + HELD_OUT_RELATIONS:
        pairs = Counter(
            (s.reference.model, s.object.model) for s in dataset if s.relation == relation
        )
        assert len(pairs) >= 10, relation


def test_generation_is_fast(generated):
    assert generated[1] < 120.0  # usually a few seconds; the limit is 2 minutes


def test_no_scene_in_collision_and_all_on_or_above_the_table(dataset):
    for scene in dataset:
        ref, obj = scene.reference_model(), scene.object_model()
        assert not in_collision(ref, scene.reference.pose, obj, scene.object.pose), scene.name
        assert min_height(ref, scene.reference.pose) == pytest.approx(0.0, abs=1e-9), scene.name
        assert min_height(obj, scene.object.pose) >= -1e-9, scene.name


def test_every_scene_is_classified_as_what_it_is_named(dataset):
    wrong = [(s.name, classify_relation(s)) for s in dataset if classify_relation(s) != s.relation]
    assert wrong == []


def test_reference_pose_and_pairs_are_randomised(dataset):
    yaws = np.array([s.reference.pose.yaw() for s in dataset])
    xy = np.array([s.reference.pose.translation[:2] for s in dataset])
    assert np.ptp(yaws) > 5.0 and np.std(xy, axis=0).min() > 0.1


def test_perception_noise_tilts_upright_objects_a_little(dataset):
    tilts = []
    for scene in dataset:
        if scene.relation in ("on_top", "next_to"):
            axis = scene.object.pose.rotation_matrix[:, 2]
            tilts.append(np.degrees(np.arccos(np.clip(axis[2], -1, 1))))
    tilts = np.array(tilts)
    assert 0.5 < np.median(tilts) < 5.0
    assert tilts.max() < 12.0


def test_generation_is_deterministic_and_seeded(dataset):
    again = generate_scenes("inside", 3, seed=0)
    for scene in again:
        original = dataset[scene.name]
        assert scene.to_json() == original.to_json()
    other = generate_scenes("inside", 3, seed=1)
    assert [s.to_json() for s in other] != [s.to_json() for s in again]


def test_small_dataset_and_bad_sizes():
    small = generate_dataset(seed=3, scenes=12, held_out_per_relation=1)
    assert len(small) == 17 and sum(small.held_out) == 5
    assert all(len(train) == 9 and len(test) == 3 for train, test in small.splits)
    with pytest.raises(ValueError):
        generate_dataset(scenes=3)


def test_splits_are_seeded_75_25_partitions_of_the_base_scenes(dataset):
    base = set(dataset.base().names)
    assert len(dataset.splits) == 15
    seen_orders = set()
    for train, test in dataset.splits:
        assert len(train) == round(0.75 * 546) and len(train) + len(test) == 546
        assert set(train) | set(test) == base and not set(train) & set(test)
        seen_orders.add(tuple(test))
    assert len(seen_orders) == 15


def test_generalization_pairs_are_unseen_in_their_relation(dataset):
    for relation, (ref, obj) in GENERALIZATION_PAIRS.items():
        used = {
            model_family(p.model)
            for s in dataset
            if s.relation == relation
            for p in (s.reference, s.object)
        }
        assert ref not in used and obj not in used
