"""The geometric judge of the interactive experiment: 1 good, 0.5 half, 0 wrong."""

from __future__ import annotations

from collections.abc import Sequence


def verdict(
    relation: str,
    reference_model,
    object_model,
    pose,
    demo_tilts: Sequence[float],
) -> tuple[float, str | None, float]:
    """(score, the relation the pose shows, its tilt in degrees).

    good (1): the dataset's relation check names ``relation``, the object rests stably
    (`teachbot.imitation.is_stable`) and is tilted like a demo's object (within
    `teachbot.imitation.TILT_TOLERANCE`); half (0.5): the relation holds but the object would
    not stay put or is held differently from every demo; wrong (0): the relation does not
    hold.
    """
    from teachbot.datasets import classify_pose
    from teachbot.geometry import tilt_degrees
    from teachbot.imitation import TILT_TOLERANCE, is_stable

    shown = classify_pose(reference_model, object_model, pose)
    tilt = float(tilt_degrees(pose.rotation_matrix[None])[0])
    if shown != relation:
        return 0.0, shown, tilt
    tilted_like_a_demo = min(abs(tilt - t) for t in demo_tilts) <= TILT_TOLERANCE
    stable = is_stable(reference_model, object_model, pose)
    return (1.0 if stable and tilted_like_a_demo else 0.5), shown, tilt


def judge(
    relation: str,
    reference_model,
    object_model,
    pose,
    demo_tilts: Sequence[float],
) -> float:
    """The score of `verdict` alone."""
    return verdict(relation, reference_model, object_model, pose, demo_tilts)[0]
