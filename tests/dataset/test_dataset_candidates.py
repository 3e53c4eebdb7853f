"""Candidate poses for the generalization experiment (paper §7.E)."""

from __future__ import annotations

import pytest

from teachbot.datasets import HELD_OUT_RELATIONS, candidate_poses, classify_pose
from teachbot.datasets.synthetic import GENERALIZATION_PAIRS
from teachbot.errors import InputError
from teachbot.geometry import Pose, in_collision, load_model, min_height


@pytest.mark.parametrize("relation", HELD_OUT_RELATIONS)
def test_75_poses_15_realise_the_relation(relation):
    ref_name, obj_name = GENERALIZATION_PAIRS[relation]
    ref, obj = load_model(f"builtin:{ref_name}"), load_model(f"builtin:{obj_name}")
    poses = candidate_poses(relation, ref, obj, seed=0)
    assert len(poses) == 75 and sum(flag for _, flag in poses) == 15
    others = set()
    for pose, correct in poses:
        assert isinstance(pose, Pose)
        assert not in_collision(ref, Pose(), obj, pose)
        assert min_height(obj, pose) >= -1e-9
        shown = classify_pose(ref, obj, pose)
        assert (shown == relation) == correct
        if not correct:
            others.add(shown)
    assert len(others) >= 3  # the wrong poses show several other relations
    again = candidate_poses(relation, ref, obj, seed=0)
    assert [(p.to_json(), f) for p, f in again] == [(p.to_json(), f) for p, f in poses]


def test_impossible_or_unknown_relation():
    with pytest.raises(InputError, match="cannot realise 'inside'"):
        candidate_poses("inside", load_model("builtin:shoe_box"), load_model("builtin:soda_can"))
    with pytest.raises(InputError, match="unknown relation"):
        candidate_poses(
            "levitating", load_model("builtin:shoe_box"), load_model("builtin:soda_can")
        )
