"""One pose search shared by several metrics: the poses described once, ranked per metric.

`teachbot.imitation.search_pose` describes every pose of its grid for the one metric it
is given.  When several metrics place the same object next to the same reference for the
same demos (the interactive experiment), the poses and their descriptors do not depend on
the metric: only the loss does.  `SharedSearch` describes the grid's poses once; `best`
then ranks them under a metric (paper eq. 2), walks them in order of loss through the
search's filters (above the table, the demos' tilts with ``match_tilt``, settled onto a
support and stable with the support options, else collision-free), rescores the settled
ones and returns the best.  Each filter's answer is a property of the pose alone, so it is
computed at most once per pose whichever metric asks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teachbot.descriptor import describe_poses, get_preset
from teachbot.geometry import ObjectModel, Pose
from teachbot.imitation import (
    TABLE_TOLERANCE,
    SearchOptions,
    is_stable,
    settle_pose,
    tilt_matches,
    upright_rotations,
)
from teachbot.imitation.physics import is_free, lowest_offsets
from teachbot.imitation.result import same_pose

# Feasible poses gathered per ranking before the settled ones are rescored (`search_pose`
# gathers 20 for one wanted pose; 5 cost a quarter of the checks).
POOL = 5


@dataclass(frozen=True)
class Placed:
    """The best feasible pose under one metric: its pose, loss and index among the poses."""

    pose: Pose
    loss: float
    index: int


class SharedSearch:
    """The poses of one search (grid × rotations, and the upright pass), described once.

    Parameters
    ----------
    reference_model, object_model : ObjectModel
        The reference stands at the origin with identity rotation.
    options : SearchOptions
        Grid, rotations, seed, preset, leaf, the upright pass (``upright_yaws``) and the
        filters (``match_tilt``, ``require_support``, ``require_stable``,
        ``max_checks``).  ``refine`` is not done (it would depend on the metric).
    demo_tilts : sequence of float, optional
        The demos' object tilts (degrees); needed with ``match_tilt``.
    upright_tilts : sequence of float, optional
        Tilts (degrees) of the upright pass instead of the options' (standing and lying):
        e.g. (0, 90, 180) lets an object rest upside down too.
    upright_on_grid : bool
        Run the upright pass on the grid itself instead of on a grid of half its step.
    """

    def __init__(
        self,
        reference_model: ObjectModel,
        object_model: ObjectModel,
        options: SearchOptions,
        demo_tilts: Sequence[float] | None = None,
        *,
        upright_tilts: Sequence[float] | None = None,
        upright_on_grid: bool = False,
    ) -> None:
        self.reference_model, self.object_model = reference_model, object_model
        self.options = options
        self.preset = get_preset(options.preset)
        self.grid = options.search_grid(reference_model, object_model)
        rotations, tilts_of_pass, tilts = options.rotation_sets(demo_tilts)
        self.demo_tilts = tilts
        passes = [(rotations, self.grid.translations())]
        if options.upright_yaws:
            upright = upright_rotations(
                options.upright_yaws, tilts_of_pass if upright_tilts is None else upright_tilts
            )
            grid = self.grid if upright_on_grid else self.grid.halved()
            passes.append((upright, grid.translations()))
        self.rotations = np.concatenate([r for r, _ in passes])
        offsets = np.cumsum([0] + [len(r) for r, _ in passes])
        self.rotation_index = np.concatenate(
            [
                np.repeat(np.arange(len(r)) + o, len(t))
                for (r, t), o in zip(passes, offsets, strict=False)
            ]
        )
        self.translations = np.concatenate([np.tile(t, (len(r), 1)) for r, t in passes])
        self._reference_points = reference_model.downsampled(options.leaf)
        self._object_points = object_model.downsampled(options.leaf)
        self.descriptors = self._describe(self.rotations[self.rotation_index], self.translations)
        self.allowed = self._allowed()
        self._feasible: dict[int, Pose | None] = {}
        self._settled_descriptor: dict[int, np.ndarray] = {}

    @property
    def count(self) -> int:
        """Poses described."""
        return len(self.translations)

    @property
    def checked(self) -> int:
        """Poses whose feasibility was decided (once each, whatever the metrics)."""
        return len(self._feasible)

    def _describe(self, rotations: np.ndarray, translations: np.ndarray) -> np.ndarray:
        out = np.empty((len(translations), self.preset.size), dtype=np.float32)
        chunk = 8192
        for start in range(0, len(translations), chunk):
            stop = start + chunk
            out[start:stop] = describe_poses(
                self._reference_points,
                self._object_points,
                rotations[start:stop],
                translations[start:stop],
                self.preset,
            )
        return out

    def _allowed(self) -> np.ndarray:
        """(P,) bool: above the table and, with ``match_tilt``, tilted like a demo."""
        lowest = lowest_offsets(self.object_model, self.rotations)[self.rotation_index]
        allowed = lowest + self.translations[:, 2] >= -TABLE_TOLERANCE
        if self.demo_tilts is not None:
            matched = tilt_matches(self.rotations, self.demo_tilts, self.options.tilt_tolerance)
            allowed &= matched[self.rotation_index]
        return allowed

    def pose(self, index: int) -> Pose:
        """The grid pose ``index`` (before settling)."""
        return Pose.from_rotation_matrix(
            self.rotations[self.rotation_index[index]], self.translations[index]
        )

    def feasible(self, index: int) -> Pose | None:
        """The pose ``index`` as the search would keep it (settled with the support
        options), or None when the search's filters reject it.  Decided once per pose."""
        if index in self._feasible:
            return self._feasible[index]
        options = self.options
        reference, obj = self.reference_model, self.object_model
        pose: Pose | None = self.pose(index)
        if options.require_support:
            tolerance = (
                self.grid.step * 1.01
                if options.support_tolerance is None
                else float(options.support_tolerance)
            )
            pose = settle_pose(reference, obj, pose, tolerance)
            if pose is not None and options.require_stable and not is_stable(reference, obj, pose):
                pose = None
        elif not is_free(reference, obj, pose):
            pose = None
        self._feasible[index] = pose
        return pose

    def losses(self, metric, demos: np.ndarray) -> np.ndarray:
        """(P,) paper eq. 2 under ``metric``: the smallest distance to any demo (chunked)."""
        demos = np.atleast_2d(np.asarray(demos, dtype=float))
        out = np.empty(self.count)
        chunk = 20_000
        for start in range(0, self.count, chunk):
            part = self.descriptors[start : start + chunk].astype(float)
            out[start : start + chunk] = np.asarray(metric.pairwise(part, demos)).min(axis=1)
        return out

    def best(self, metric, demos: np.ndarray) -> Placed | None:
        """The best feasible pose under ``metric`` for ``demos`` (their descriptors).

        Poses are walked in order of loss (ties by index), at most ``options.max_checks``;
        the first `POOL` feasible distinct ones are kept and, when settled, rescored at their
        settled poses; the lowest loss wins.  None when no pose is feasible.
        """
        loss = np.where(self.allowed, self.losses(metric, demos), np.inf)
        found: list[tuple[int, Pose]] = []
        checked = 0
        for i in np.argsort(loss, kind="stable"):
            if not np.isfinite(loss[i]) or checked >= self.options.max_checks:
                break
            checked += 1
            pose = self.feasible(int(i))
            if pose is None or any(same_pose(pose, p) for _, p in found):
                continue
            found.append((int(i), pose))
            if len(found) >= POOL:
                break
        if not found:
            return None
        if self.options.require_support:
            scores = self._rescored(metric, demos, found)
        else:
            scores = np.array([loss[i] for i, _ in found])
        k = int(np.argmin(scores))
        return Placed(found[k][1], float(scores[k]), found[k][0])

    def _rescored(self, metric, demos: np.ndarray, found: list[tuple[int, Pose]]) -> np.ndarray:
        missing = [(i, p) for i, p in found if i not in self._settled_descriptor]
        if missing:
            rows = self._describe(
                np.stack([p.rotation_matrix for _, p in missing]),
                np.stack([p.translation for _, p in missing]),
            )
            for (i, _), row in zip(missing, rows, strict=True):
                self._settled_descriptor[i] = row
        X = np.stack([self._settled_descriptor[i] for i, _ in found]).astype(float)
        return np.asarray(metric.pairwise(X, np.atleast_2d(demos))).min(axis=1)
