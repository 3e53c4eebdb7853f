"""The six base relations imitated with new objects (issue 5's check of the pose search).

For each base relation: a library object pair of the relation that the relation's base
scenes use least, and as demos every base scene of the relation that uses neither object.
Shared by `tests/imitation` and `benchmarks/pose_search.py --relations`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ImitationCase:
    """One base relation to imitate with a pair of objects its demos never use."""

    relation: str
    demos: list[int]  # indices into the dataset's scenes
    reference: str  # model spec, e.g. "builtin:bowl"
    object: str


def imitation_cases(dataset) -> list[ImitationCase]:
    """One `ImitationCase` per base relation of ``dataset`` (a `teachbot.datasets.Dataset`)."""
    from teachbot.datasets import BASE_RELATIONS
    from teachbot.datasets.objects import model_family
    from teachbot.datasets.synthetic import relation_pairs

    base = [i for i, held in enumerate(dataset.held_out) if not held]
    cases = []
    for relation in BASE_RELATIONS:
        index = [i for i in base if dataset.scenes[i].relation == relation]

        def models(i: int) -> set[str]:
            # Families: a demo with an instance builtin:cup@… uses the cup.
            scene = dataset.scenes[i]
            return {model_family(scene.reference.model), model_family(scene.object.model)}

        def uses(pair: tuple[str, str], index: list[int] = index) -> int:
            return sum(bool(models(i) & set(pair)) for i in index)

        ref, obj = min(relation_pairs(relation), key=lambda pair: (uses(pair), pair))
        demos = [i for i in index if not models(i) & {ref, obj}]
        cases.append(ImitationCase(relation, demos, f"builtin:{ref}", f"builtin:{obj}"))
    return cases
