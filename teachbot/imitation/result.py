"""What the pose search returns: candidate poses with their loss, and the whole result."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from teachbot.geometry import Pose
from teachbot.imitation.grid import Grid

if TYPE_CHECKING:
    from teachbot.imitation.options import SearchOptions


@dataclass(frozen=True)
class Candidate:
    """A searched pose of the object (world frame; the reference at the origin, identity)."""

    pose: Pose
    loss: float
    collision_free: bool = True

    def to_json(self) -> dict:
        return {
            **self.pose.to_json(),
            "loss": float(self.loss),
            "collision_free": self.collision_free,
        }


@dataclass
class SearchResult:
    """What `search_pose` found.

    Attributes
    ----------
    poses : list of Candidate
        Feasible poses, best (lowest loss) first; at most ``top``.
    evaluated : int
        Poses whose descriptor was computed (grid, upright pass and refinement).
    seconds : float
        Wall time of the whole search.
    cancelled : bool
        True when the cancel event stopped the search early (``poses`` then come from the
        poses evaluated so far).
    checked : int
        Poses checked for feasibility.
    grid : Grid or None
        The translation grid used.
    timings : dict
        Seconds per stage: ``descriptors``, ``grid``, ``feasibility``, ``upright``, ``refine``.
    options : SearchOptions or None
        The options the search ran with.
    matched : bool
        False when the search was given the demos' contacts and no feasible pose touched,
        covered and hung over as they did: ``poses`` are then the best of the others.
    """

    poses: list[Candidate]
    evaluated: int
    seconds: float
    cancelled: bool = False
    checked: int = 0
    grid: Grid | None = None
    timings: dict[str, float] = field(default_factory=dict)
    options: SearchOptions | None = None
    matched: bool = True

    @property
    def best(self) -> Candidate | None:
        return self.poses[0] if self.poses else None

    def to_json(self) -> dict:
        return {
            "poses": [c.to_json() for c in self.poses],
            "evaluated": int(self.evaluated),
            "seconds": float(self.seconds),
            "cancelled": self.cancelled,
            "matched": self.matched,
        }


def same_pose(a: Pose, b: Pose) -> bool:
    """Whether two poses are the same up to rounding (0.1 mm, 1e-6 in the rotation)."""
    return bool(
        np.allclose(a.translation, b.translation, atol=1e-4)
        and np.allclose(a.rotation_matrix, b.rotation_matrix, atol=1e-6)
    )


def merge(a: list[Candidate], b: list[Candidate]) -> list[Candidate]:
    """Both lists' candidates, best first, each pose once."""
    merged: list[Candidate] = []
    for candidate in sorted(a + b, key=lambda c: c.loss):
        if not any(same_pose(candidate.pose, c.pose) for c in merged):
            merged.append(candidate)
    return merged
