"""Candidate poses for the generalization experiment (paper §7.E)."""

from __future__ import annotations

from teachbot.geometry import ObjectModel, Pose


def candidate_poses(
    relation: str, reference_model: ObjectModel, object_model: ObjectModel, seed: int = 0
) -> list[tuple[Pose, bool]]:
    raise NotImplementedError
