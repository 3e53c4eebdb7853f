"""The synthetic household spatial-relations dataset (DESIGN.md §9).

546 scenes over the six base relations of the Freiburg set, plus 30 scenes for each of five
held-out relations (paper §7.E).  A scene puts a reference object on the table with a random
heading and position and places a second object with the relation's generator
(`teachbot.datasets.generators`): collision-free, physically supported, with perception-like
pose noise, seeded and deterministic.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache, lru_cache

import numpy as np

from teachbot.datasets.analysis import ModelInfo, model_info
from teachbot.datasets.candidates import candidate_poses
from teachbot.datasets.generators import GENERATORS
from teachbot.datasets.layout import Dataset, make_splits
from teachbot.datasets.objects import HOUSEHOLD_OBJECTS, model_spec
from teachbot.datasets.placement import ContactSearch, yaw_matrix
from teachbot.datasets.relations import (
    BASE_RELATIONS,
    HELD_OUT_RELATIONS,
    RELATIONS,
    classify_relation,
)
from teachbot.geometry import Pose, load_model
from teachbot.scene import Placement, Scene

__all__ = [
    "BASE_RELATIONS",
    "GENERALIZATION_PAIRS",
    "HELD_OUT_RELATIONS",
    "RELATIONS",
    "candidate_poses",
    "classify_relation",
    "generate_dataset",
    "generate_scenes",
]

SOURCE = "synthetic"
TABLE_HALF_SIZE = 0.30  # reference objects stand anywhere in a 60 cm square of table
MAX_TRIES = 200

# For the generalization experiment (paper §7.E): per held-out relation, a (reference, object)
# pair whose two models never appear in that relation's demonstrations.
GENERALIZATION_PAIRS: dict[str, tuple[str, str]] = {
    "lying_on_top": ("cracker_box", "soda_can"),
    "upside_down_on_top": ("shoe_box", "cup"),
    "next_to_far": ("pot", "juice_carton"),
    "over_the_edge": ("shoe_box", "book"),
    "lying_next_to": ("bowl_large", "oil_bottle"),
}


@lru_cache(maxsize=1)
def _library_infos() -> dict[str, ModelInfo]:
    return {name: model_info(load_model(model_spec(name))) for name in HOUSEHOLD_OBJECTS}


@cache
def relation_pairs(relation: str) -> tuple[tuple[str, str], ...]:
    """The (reference, object) library pairs a relation's demonstrations are drawn from."""
    infos = _library_infos()
    generator = GENERATORS[relation]
    excluded = set(GENERALIZATION_PAIRS.get(relation, ()))
    return tuple(
        (ref, obj)
        for ref in HOUSEHOLD_OBJECTS
        for obj in HOUSEHOLD_OBJECTS
        if ref not in excluded and obj not in excluded and generator.accepts(infos[ref], infos[obj])
    )


def _scene(
    name: str,
    relation: str,
    ref: str,
    obj: str,
    rotation: np.ndarray,
    translation: np.ndarray,
    rng: np.random.Generator,
) -> Scene:
    """Put the reference on the table with a random heading and position; the object follows."""
    heading = yaw_matrix(rng.uniform(0.0, 2 * np.pi))
    position = np.array([*rng.uniform(-TABLE_HALF_SIZE, TABLE_HALF_SIZE, 2), 0.0])
    return Scene(
        name=name,
        reference=Placement(model_spec(ref), Pose.from_rotation_matrix(heading, position)),
        object=Placement(
            model_spec(obj),
            Pose.from_rotation_matrix(heading @ rotation, heading @ translation + position),
        ),
        relation=relation,
        source=SOURCE,
    )


def generate_scenes(
    relation: str,
    count: int,
    seed: int = 0,
    start: int = 1,
    on_scene: Callable[[], None] | None = None,
) -> list[Scene]:
    """``count`` scenes of one relation, named ``RELATION_0001`` onwards.

    Scene ``i`` depends only on (seed, relation, i), so a longer run extends a shorter one.
    ``on_scene()`` is called after each scene.
    """
    if relation not in GENERATORS:
        raise ValueError(f"unknown relation {relation!r} (known: {', '.join(RELATIONS)})")
    infos = _library_infos()
    pairs = relation_pairs(relation)
    generator = GENERATORS[relation]
    scenes = []
    for index in range(start, start + count):
        rng = np.random.default_rng([seed, RELATIONS.index(relation), index])
        for _ in range(MAX_TRIES):
            ref, obj = pairs[rng.integers(len(pairs))]
            search = ContactSearch(infos[ref].model, infos[obj].model)
            pose = generator(rng, infos[ref], infos[obj], search)
            if pose is not None:
                scenes.append(_scene(f"{relation}_{index:04d}", relation, ref, obj, *pose, rng))
                if on_scene is not None:
                    on_scene()
                break
        else:
            raise RuntimeError(f"could not generate {relation} scene {index} in {MAX_TRIES} tries")
    return scenes


def _split_counts(total: int, parts: int) -> list[int]:
    base, extra = divmod(total, parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


def generate_dataset(
    seed: int = 0,
    scenes: int = 546,
    held_out_per_relation: int = 30,
    progress: Callable[[int, int], None] | None = None,
) -> Dataset:
    """Generate the synthetic dataset.

    Parameters
    ----------
    seed : int
        Everything (pairs, poses, noise, splits) follows from it.
    scenes : int
        Number of base-relation scenes, spread evenly over `BASE_RELATIONS`.
    held_out_per_relation : int
        Scenes of each of the `HELD_OUT_RELATIONS`.
    progress : callable, optional
        Called as ``progress(done, total)`` after each scene.

    Returns
    -------
    Dataset
        Base scenes first, then held-out scenes; 15 seeded 75 / 25 splits of the base scenes.
    """
    if scenes < len(BASE_RELATIONS):
        raise ValueError(f"scenes must be at least {len(BASE_RELATIONS)}, got {scenes}")
    if held_out_per_relation < 0:
        raise ValueError("held_out_per_relation must not be negative")
    plan = list(zip(BASE_RELATIONS, _split_counts(scenes, len(BASE_RELATIONS)), strict=True))
    plan += [(relation, held_out_per_relation) for relation in HELD_OUT_RELATIONS]
    total = sum(count for _, count in plan)
    all_scenes: list[Scene] = []
    held_out: list[bool] = []
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    for relation, count in plan:
        made = generate_scenes(relation, count, seed, on_scene=tick)
        all_scenes += made
        held_out += [relation in HELD_OUT_RELATIONS] * len(made)
    base_names = [s.name for s, h in zip(all_scenes, held_out, strict=True) if not h]
    return Dataset(all_scenes, held_out, make_splits(base_names, seed), None)
