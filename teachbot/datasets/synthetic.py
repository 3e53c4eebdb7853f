"""The synthetic household spatial-relations dataset (DESIGN.md §9).

546 scenes over the six base relations of the Freiburg set, plus 30 scenes for each of five
held-out relations (paper §7.E).  A scene puts a reference object on the table with a random
heading and position and places a second object with the relation's generator
(`teachbot.datasets.generators`): collision-free, physically supported, with perception-like
pose noise, seeded and deterministic.

Object variety (`Variety`): every scene draws its two objects as instances of the library's
families with randomised dimensions and proportions (`teachbot.datasets.objects.draw_instance`),
so that two scenes rarely share an identical object, and puts about one reference in four on
the table lying on its side or upside down, as in the real Freiburg scenes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

from teachbot.datasets.analysis import ModelInfo, model_info
from teachbot.datasets.candidates import candidate_poses
from teachbot.datasets.generators import GENERATORS, LIE_X, LIE_Y, UPSIDE_DOWN
from teachbot.datasets.layout import Dataset, make_splits
from teachbot.datasets.objects import (
    BOTTLE,
    BOX,
    CONTAINER,
    CYLINDER,
    HOUSEHOLD_OBJECTS,
    draw_instance,
    model_spec,
    object_kind,
)
from teachbot.datasets.placement import ContactSearch, yaw_matrix
from teachbot.datasets.relations import (
    BASE_RELATIONS,
    HELD_OUT_RELATIONS,
    RELATIONS,
    classify_relation,
)
from teachbot.geometry import ObjectModel, Pose, load_model
from teachbot.scene import Placement, Scene

__all__ = [
    "BASE_RELATIONS",
    "GENERALIZATION_PAIRS",
    "HELD_OUT_RELATIONS",
    "RELATIONS",
    "Variety",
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


# How a reference that is not upright may lie on the table, per kind (a box on either side,
# a can or bottle on its side, a cup or bowl upside down).
REFERENCE_ROTATIONS: dict[str, tuple[np.ndarray, ...]] = {
    BOX: (LIE_X, LIE_Y),
    CYLINDER: (LIE_X,),
    BOTTLE: (LIE_X,),
    CONTAINER: (UPSIDE_DOWN,),
}


@dataclass(frozen=True)
class Variety:
    """How varied the generated objects are.

    Attributes
    ----------
    instances : bool
        Draw each scene's objects as random instances of the library's families
        (``builtin:NAME@SXxSYxSZ``); ``False``: the 32 library models themselves.
    non_upright : float
        Share of each relation's scenes that try a reference lying on its side or upside
        down (`REFERENCE_ROTATIONS`), for relations that admit one (not "inside"); a scene
        whose tries fail falls back to an upright reference.
    """

    instances: bool = True
    non_upright: float = 0.38


#: The dataset before object variety: fixed library models, references upright.
FIXED_OBJECTS = Variety(instances=False, non_upright=0.0)


def _reference_view(model: ObjectModel, rotation: np.ndarray) -> tuple[ObjectModel, np.ndarray]:
    """The model turned by ``rotation`` and stood on z = 0 with its footprint centred: the
    upright model the generators see.  Returns it and the offset c (its points are R p + c)."""
    import trimesh

    vertices = model.mesh.vertices @ rotation.T
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    offset = -np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]])
    mesh = trimesh.Trimesh(vertices + offset, model.mesh.faces, process=False)
    view = ObjectModel(name=model.name, mesh=mesh, points=model.points @ rotation.T + offset)
    return view, offset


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
    lying: tuple[np.ndarray, np.ndarray] | tuple[()] = (),
) -> Scene:
    """Put the reference on the table with a random heading and position; the object follows.

    ``ref`` and ``obj`` are model specs.  A reference lying on the table (``lying`` =
    (reference_rotation, reference_offset)) is the model turned by the rotation and moved by
    the offset (`_reference_view`).
    """
    reference_rotation, reference_offset = lying if lying else (None, None)
    heading = yaw_matrix(rng.uniform(0.0, 2 * np.pi))
    position = np.array([*rng.uniform(-TABLE_HALF_SIZE, TABLE_HALF_SIZE, 2), 0.0])
    ref_rotation, ref_position = heading, position
    if reference_rotation is not None:
        ref_rotation = heading @ reference_rotation
        ref_position = heading @ reference_offset + position
    return Scene(
        name=name,
        reference=Placement(ref, Pose.from_rotation_matrix(ref_rotation, ref_position)),
        object=Placement(
            obj,
            Pose.from_rotation_matrix(heading @ rotation, heading @ translation + position),
        ),
        relation=relation,
        source=SOURCE,
    )


@cache
def lying_reference_pairs(relation: str) -> tuple[tuple[str, str, int], ...]:
    """The (reference, object, rotation index into `REFERENCE_ROTATIONS`) library triples for
    which the relation accepts the reference lying on the table that way."""
    infos = _library_infos()
    generator = GENERATORS[relation]
    out = []
    for ref, obj in relation_pairs(relation) + _upright_rejected_pairs(relation):
        for number in range(len(REFERENCE_ROTATIONS.get(object_kind(ref), ()))):
            if generator.accepts(_lying_view_info(ref, number), infos[obj]):
                out.append((ref, obj, number))
    return tuple(sorted(set(out)))


@cache
def _upright_rejected_pairs(relation: str) -> tuple[tuple[str, str], ...]:
    """Library pairs outside `relation_pairs` that could still work with a lying reference."""
    excluded = set(GENERALIZATION_PAIRS.get(relation, ()))
    accepted = set(relation_pairs(relation))
    return tuple(
        (ref, obj)
        for ref in HOUSEHOLD_OBJECTS
        for obj in HOUSEHOLD_OBJECTS
        if ref != obj
        and ref not in excluded
        and obj not in excluded
        and (ref, obj) not in accepted
        and object_kind(ref) in REFERENCE_ROTATIONS
    )


@cache
def _lying_view_info(ref: str, number: int) -> ModelInfo:
    rotation = REFERENCE_ROTATIONS[object_kind(ref)][number]
    return model_info(_reference_view(_library_infos()[ref].model, rotation)[0])


LYING_TRIES = 40  # tries at a lying reference before a scene falls back to an upright one


def generate_scenes(
    relation: str,
    count: int,
    seed: int = 0,
    start: int = 1,
    on_scene: Callable[[], None] | None = None,
    variety: Variety = Variety(),
) -> list[Scene]:
    """``count`` scenes of one relation, named ``RELATION_0001`` onwards.

    Scene ``i`` depends only on (seed, relation, i, variety), so a longer run extends a
    shorter one.  ``on_scene()`` is called after each scene.
    """
    if relation not in GENERATORS:
        raise ValueError(f"unknown relation {relation!r} (known: {', '.join(RELATIONS)})")
    infos = _library_infos()
    pairs = relation_pairs(relation)
    lying_pairs = lying_reference_pairs(relation) if variety.non_upright > 0.0 else ()
    generator = GENERATORS[relation]
    scenes = []
    for index in range(start, start + count):
        rng = np.random.default_rng([seed, RELATIONS.index(relation), index])
        lying_tries = 0
        if lying_pairs and rng.random() < variety.non_upright:
            lying_tries = LYING_TRIES
        for attempt in range(MAX_TRIES):
            rotation = None
            if attempt < lying_tries:
                ref, obj, number = lying_pairs[rng.integers(len(lying_pairs))]
                rotation = REFERENCE_ROTATIONS[object_kind(ref)][number]
            else:
                ref, obj = pairs[rng.integers(len(pairs))]
            drawn = _draw_pair(rng, ref, obj, variety, infos, rotation)
            ref_spec, obj_spec, ref_info, obj_info, lying = drawn
            if ref_info is not infos[ref] and not generator.accepts(ref_info, obj_info):
                continue
            search = ContactSearch(ref_info.model, obj_info.model)
            pose = generator(rng, ref_info, obj_info, search)
            if pose is not None:
                name = f"{relation}_{index:04d}"
                scenes.append(_scene(name, relation, ref_spec, obj_spec, *pose, rng, lying))
                if on_scene is not None:
                    on_scene()
                break
        else:
            raise RuntimeError(f"could not generate {relation} scene {index} in {MAX_TRIES} tries")
    return scenes


def _draw_pair(
    rng: np.random.Generator,
    ref: str,
    obj: str,
    variety: Variety,
    infos: dict[str, ModelInfo],
    rotation: np.ndarray | None = None,
) -> tuple[str, str, ModelInfo, ModelInfo, tuple]:
    """The specs and infos of one try's two objects (instances of the families ``ref`` and
    ``obj`` when ``variety.instances``), with the reference turned by ``rotation`` onto the
    table when given; and how the reference lies (``()``: upright)."""
    if not variety.instances and rotation is None:
        return model_spec(ref), model_spec(obj), infos[ref], infos[obj], ()
    ref_spec, obj_spec = model_spec(ref), model_spec(obj)
    if variety.instances:
        ref_spec, obj_spec = draw_instance(ref, rng), draw_instance(obj, rng)
    ref_info = model_info(load_model(ref_spec))
    obj_info = model_info(load_model(obj_spec))
    if rotation is None:
        return ref_spec, obj_spec, ref_info, obj_info, ()
    view, offset = _reference_view(ref_info.model, rotation)
    return ref_spec, obj_spec, model_info(view), obj_info, (rotation, offset)


def _split_counts(total: int, parts: int) -> list[int]:
    base, extra = divmod(total, parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


def generate_dataset(
    seed: int = 0,
    scenes: int = 546,
    held_out_per_relation: int = 30,
    progress: Callable[[int, int], None] | None = None,
    variety: Variety = Variety(),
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
    variety : Variety
        Object instances and non-upright references (`FIXED_OBJECTS`: the 32 library
        models, always upright).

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
        made = generate_scenes(relation, count, seed, on_scene=tick, variety=variety)
        all_scenes += made
        held_out += [relation in HELD_OUT_RELATIONS] * len(made)
    base_names = [s.name for s, h in zip(all_scenes, held_out, strict=True) if not h]
    return Dataset(all_scenes, held_out, make_splits(base_names, seed), None)
