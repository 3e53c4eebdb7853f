"""What one running search knows and has counted: the state its passes share."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teachbot.descriptor import Preset
from teachbot.geometry import ObjectModel
from teachbot.imitation.grid import Grid
from teachbot.imitation.options import SearchOptions

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class SearchStage:
    """Where a search is, for a person watching it (`search_pose`'s ``stage`` callback).

    Attributes
    ----------
    phase : str
        ``grid`` (describing the grid's poses), ``upright`` (the upright pass), ``refine``
        (local refinement), or ``feasible`` (walking poses in order of loss: settling,
        collision and stability checks).
    done, total : int
        Poses described (``done`` of ``total`` over all describing phases); in the
        ``feasible`` walk: poses checked and the most that will be checked.
    found : int
        Feasible poses found so far in the current walk (0 while describing).
    wanted : int
        How many the walk looks for (it stops once it has them).
    """

    phase: str
    done: int
    total: int
    found: int = 0
    wanted: int = 0


Stage = Callable[[SearchStage], None]


@dataclass
class SearchState:
    """The inputs of one search, checked, and its running counts.

    Attributes
    ----------
    options : SearchOptions
    preset : Preset
    demos : (D, K) array
        The demonstrations' descriptors.
    metric
        Anything with ``pairwise(A, B)``.
    reference_model, object_model : ObjectModel
    reference_points, object_points : arrays
        The clouds the descriptor sees (downsampled at ``options.leaf``).
    grid : Grid
        The translation grid of the first pass.
    rotations : (R, 3, 3) array
        The first pass's rotations (only those tilted like a demo with ``match_tilt``).
    upright_tilts : list of float
        The upright pass's tilts (degrees).
    demo_tilts : (D,) array or None
        The demos' tilts when ``options.match_tilt``.
    support_tolerance : float
        Largest drop (m) that still counts as resting.
    workers : int
        Threads over chunks of translations.
    total : int
        Poses the whole search describes (what ``progress`` counts towards).
    evaluated, checked : int
        Poses described and poses checked for feasibility so far.
    timings : dict
        Seconds per stage.
    demo_contacts : DemoContacts or None
        What the demos' objects touched and how far from the reference, when matched
        (``options.match_contact``).
    unmatched : list of Candidate
        Feasible poses that touch otherwise (returned when no pose matches).
    """

    options: SearchOptions
    preset: Preset
    demos: np.ndarray
    metric: object
    reference_model: ObjectModel
    object_model: ObjectModel
    reference_points: np.ndarray
    object_points: np.ndarray
    grid: Grid
    rotations: np.ndarray
    upright_tilts: list[float]
    demo_tilts: np.ndarray | None
    support_tolerance: float
    workers: int
    progress: Progress | None = None
    cancel: threading.Event | None = None
    stage: Stage | None = None
    total: int = 0
    evaluated: int = 0
    checked: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    demo_contacts: Any = None  # teachbot.imitation.contact.DemoContacts
    unmatched: list = field(default_factory=list)

    def cancelled(self) -> bool:
        return self.cancel is not None and self.cancel.is_set()

    def tell(self, phase: str, done: int, total: int, found: int = 0, wanted: int = 0) -> None:
        """Tell the ``stage`` watcher where the search is (when there is one)."""
        if self.stage is not None:
            self.stage(SearchStage(phase, done, total, found, wanted))
