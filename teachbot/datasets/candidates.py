"""Candidate poses for the generalization experiment (paper §7.E).

For a relation and two objects, 75 poses of the object relative to the reference standing
upright at the origin: 15 realise the relation, 60 realise other relations.  A metric ranks
them by the loss of paper eq. 2; ideally the 15 correct ones come first.
"""

from __future__ import annotations

import numpy as np

from teachbot.datasets.analysis import model_info
from teachbot.datasets.generators import GENERATORS
from teachbot.datasets.placement import ContactSearch
from teachbot.datasets.relations import RELATIONS, placement_facts, relation_from_facts
from teachbot.errors import InputError
from teachbot.geometry import ObjectModel, Pose

CORRECT = 15
TOTAL = 75
TRIES_PER_POSE = 25


def candidate_poses(
    relation: str,
    reference_model: ObjectModel,
    object_model: ObjectModel,
    seed: int = 0,
) -> list[tuple[Pose, bool]]:
    """75 collision-free poses of ``object_model`` relative to ``reference_model``.

    Parameters
    ----------
    relation : str
        One of `teachbot.datasets.relations.RELATIONS`.
    reference_model, object_model : ObjectModel
        The reference stands upright at the origin with identity rotation.
    seed : int

    Returns
    -------
    list of (Pose, bool)
        In a seeded random order; ``True`` for the 15 poses that realise ``relation``, ``False``
        for the 60 that realise other relations (spread over as many as the pair allows).

    Raises
    ------
    InputError
        The relation is unknown, or cannot be realised with these two objects.
    """
    if relation not in GENERATORS:
        raise InputError(f"unknown relation {relation!r} (known: {', '.join(RELATIONS)})")
    ref, obj = model_info(reference_model), model_info(object_model)
    search = ContactSearch(reference_model, object_model)
    rng = np.random.default_rng([seed, RELATIONS.index(relation), TOTAL])

    def make(name: str) -> Pose | None:
        pose = GENERATORS[name](rng, ref, obj, search)
        if pose is None:
            return None
        shown = relation_from_facts(placement_facts(ref, obj, *pose, search))
        if (name == relation) != (shown == relation):
            return None
        return Pose.from_rotation_matrix(*pose)

    correct = []
    for _ in range(CORRECT * TRIES_PER_POSE):
        if len(correct) == CORRECT:
            break
        pose = make(relation)
        if pose is not None:
            correct.append(pose)
    if len(correct) < CORRECT:
        raise InputError(
            f"cannot realise '{relation}' with {object_model.name} and {reference_model.name} "
            f"(found {len(correct)} of {CORRECT} poses)"
        )
    others: list[Pose] = []
    pool = [name for name in RELATIONS if name != relation]
    failures = dict.fromkeys(pool, 0)
    while len(others) < TOTAL - CORRECT and pool:
        for name in list(pool):
            if len(others) == TOTAL - CORRECT:
                break
            pose = make(name)
            if pose is None:
                failures[name] += 1
                if failures[name] >= TRIES_PER_POSE:
                    pool.remove(name)
            else:
                failures[name] = 0
                others.append(pose)
    if len(others) < TOTAL - CORRECT:
        raise InputError(
            f"cannot find {TOTAL - CORRECT} poses of other relations for {object_model.name} "
            f"and {reference_model.name}"
        )
    labelled = [(p, True) for p in correct] + [(p, False) for p in others]
    order = rng.permutation(len(labelled))
    return [labelled[i] for i in order]
