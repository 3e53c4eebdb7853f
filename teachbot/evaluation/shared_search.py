"""One pose search shared by several metrics: the poses described once, ranked per metric.

`teachbot.imitation.search_pose` describes every pose of its search for the one metric it
is given.  When several metrics place the same object next to the same reference for the
same demos (the interactive experiment), the poses and their descriptors do not depend on
the metric: only the loss does.  `SharedSearch` describes them once: the grid × the
rotations, the upright pass and, with ``rest_poses``, the rest poses (every rest rotation
dropped onto the reference's height map at every x, y of the rest grid,
`teachbot.imitation.rest`).  `best` then runs `search_pose`'s passes under one metric
(paper eq. 2): each pass's poses walked in order of loss through the search's filters
(above the table, the demos' tilts with ``match_tilt``, settled onto a support and stable
with the support options, else collision-free; touching as a demo's object did with
``match_contact`` and the demos' contacts), the kept ones rescored at their settled poses
and merged by loss.  The steps of the rest pass chosen by loss are run per metric, as
`search_pose` runs them: which tilted rest poses are slid to lean on the reference
(`lean_pose`) and the rest poses tried nearby the best found.  Every answer that is a
property of the pose alone — settled pose, stability, collision, contact, a leaning pose,
a descriptor — is computed at most once per pose whichever metric asks.

Not done: ``refine`` (finer local grids whose seeds and tilts follow the metric).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from teachbot.descriptor import describe_poses, get_preset
from teachbot.geometry import ObjectModel, Pose, tilt_degrees
from teachbot.imitation import (
    TABLE_TOLERANCE,
    Candidate,
    SearchOptions,
    is_stable,
    settle_pose,
    tilt_matches,
    upright_rotations,
)
from teachbot.imitation.contact import Contact, DemoContacts, pose_contact
from teachbot.imitation.loss import losses
from teachbot.imitation.physics import is_free, lowest_offsets
from teachbot.imitation.rest import (
    NEARBY_SEEDS,
    UPRIGHT_BELOW,
    height_map,
    lean_pose,
    leaning_seeds,
    nearby_rest_poses,
    rest_grid,
    rest_heights,
    rest_rotations,
)
from teachbot.imitation.result import merge, same_pose
from teachbot.imitation.search import FIRST_CHECKS_SHARE, SETTLED_POOL


@dataclass(frozen=True)
class Placed:
    """The best pose under one metric: its pose, loss and id (the same for the same pose
    whichever metric placed it, within one `SharedSearch`)."""

    pose: Pose
    loss: float
    index: int


@dataclass
class _Poses:
    """Poses of one pass: pose i is ``rotations[rotation_index[i]]`` at ``translations[i]``."""

    rotations: np.ndarray  # (R, 3, 3)
    rotation_index: np.ndarray  # (P,)
    translations: np.ndarray  # (P, 3)
    descriptors: np.ndarray  # (P, K) float32
    allowed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # (P,)

    def __len__(self) -> int:
        return len(self.translations)


@dataclass
class _Walk:
    """One metric's search: its metric, demos and the unmatched poses it kept."""

    metric: object
    demos: np.ndarray
    unmatched: list[Candidate] = field(default_factory=list)


def _key(rotation: np.ndarray, translation: np.ndarray) -> bytes:
    return (
        np.ascontiguousarray(rotation, float).tobytes()
        + np.ascontiguousarray(translation, float).tobytes()
    )


class SharedSearch:
    """The poses of one search (grid × rotations, the upright pass, the rest poses),
    described once and searched per metric as `search_pose` searches them.

    Parameters
    ----------
    reference_model, object_model : ObjectModel
        The reference stands at the origin with identity rotation.
    options : SearchOptions
        Grid, rotations, seed, preset, leaf, top, the upright pass (``upright_yaws``),
        the rest pass (``rest_poses``) and the filters (``match_tilt``,
        ``require_support``, ``require_stable``, ``match_contact``, ``max_checks``).
        ``refine`` is not done (it would depend on the metric).
    demo_tilts : sequence of float, optional
        The demos' object tilts (degrees); needed with ``match_tilt``.
    demo_contacts : sequence of Contact, optional
        What each demo's object touched (`teachbot.imitation.contact.scene_contact`); used
        with ``match_contact`` (without them nothing is matched, as in `search_pose`).
    upright_tilts : sequence of float, optional
        Tilts (degrees) of the upright and the rest pass instead of the options' (standing
        and lying): e.g. (0, 90, 180) lets an object rest upside down too.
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
        demo_contacts: Sequence[Contact] | None = None,
        upright_tilts: Sequence[float] | None = None,
        upright_on_grid: bool = False,
    ) -> None:
        self.reference_model, self.object_model = reference_model, object_model
        self.options = options
        self.preset = get_preset(options.preset)
        self.grid = options.search_grid(reference_model, object_model, demo_contacts)
        rotations, tilts_of_pass, tilts = options.rotation_sets(demo_tilts)
        self.demo_tilts = tilts
        self.demo_contacts = (
            DemoContacts.of(demo_contacts)
            if options.match_contact and demo_contacts is not None
            else None
        )
        self.support_tolerance = (
            self.grid.step * 1.01
            if options.support_tolerance is None
            else float(options.support_tolerance)
        )
        pass_tilts = list(tilts_of_pass if upright_tilts is None else upright_tilts)
        self._reference_points = reference_model.downsampled(options.leaf)
        self._object_points = object_model.downsampled(options.leaf)
        self._settled: dict[bytes, Pose | None] = {}
        self._stable: dict[bytes, bool] = {}
        self._touches: dict[bytes, bool] = {}
        self._described: dict[bytes, np.ndarray] = {}
        self._leaning: dict[int, np.ndarray | None] = {}
        self._ids: dict[bytes, int] = {}
        self.passes: list[_Poses] = [self._pass(rotations, self.grid.translations())]
        if options.upright_yaws:
            grid = self.grid if upright_on_grid else self.grid.halved()
            upright = upright_rotations(options.upright_yaws, pass_tilts)
            self.passes.append(self._pass(upright, grid.translations()))
        self.rest: _Poses | None = None
        if options.rest_poses:
            self._heights = height_map(reference_model)
            self.rest = self._rest_poses(pass_tilts)

    # ------------------------------------------------------------------ shared poses

    def _pass(self, rotations: np.ndarray, translations: np.ndarray) -> _Poses:
        """The rotations × the translations (T, 3), or one set each (R, T, 3), rotation-major."""
        per_rotation = translations.ndim == 3
        n = translations.shape[-2]
        index = np.repeat(np.arange(len(rotations)), n)
        moved = (
            translations.reshape(-1, 3)
            if per_rotation
            else np.tile(translations, (len(rotations), 1))
        )
        poses = _Poses(rotations, index, moved, self._describe(rotations[index], moved))
        poses.allowed = self._allowed(poses)
        return poses

    def _rest_poses(self, tilts: list[float]) -> _Poses:
        """`search_pose`'s rest poses: the upright rest rotations on the half-step rest
        grid, the tilted ones on the rest grid, each dropped onto the height map."""
        rotations = rest_rotations(tilts)
        upright = tilt_degrees(rotations) < UPRIGHT_BELOW
        around = rest_grid(self.grid, self.reference_model, self.object_model)
        self._rest_step = around.step
        parts = []
        for chosen, grid in ((upright, around.halved()), (~upright, around)):
            if not chosen.any():
                continue
            rots = rotations[chosen]
            xy = np.stack(np.meshgrid(grid.axis(grid.x), grid.axis(grid.y), indexing="ij"), -1)
            xy = xy.reshape(-1, 2)
            z = rest_heights(self._heights, self.object_model, rots, xy)
            moved = np.concatenate([np.broadcast_to(xy, (len(rots), len(xy), 2)), z[..., None]], -1)
            parts.append(self._pass(rots, moved))
        return _joined(parts)

    @property
    def count(self) -> int:
        """Poses described before any metric asked (grid, upright pass, rest poses)."""
        return sum(len(p) for p in self.passes) + (0 if self.rest is None else len(self.rest))

    @property
    def checked(self) -> int:
        """Poses whose feasibility was decided (once each, whatever the metrics)."""
        return len(self._settled)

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

    def _allowed(self, poses: _Poses) -> np.ndarray:
        """(P,) bool: above the table and, with ``match_tilt``, tilted like a demo."""
        lowest = lowest_offsets(self.object_model, poses.rotations)[poses.rotation_index]
        allowed = lowest + poses.translations[:, 2] >= -TABLE_TOLERANCE
        if self.demo_tilts is not None:
            matched = tilt_matches(poses.rotations, self.demo_tilts, self.options.tilt_tolerance)
            allowed &= matched[poses.rotation_index]
        return allowed

    def _descriptors(self, rotations: np.ndarray, translations: np.ndarray) -> np.ndarray:
        """Descriptors of the poses (N, 3, 3), (N, 3), each described once."""
        keys = [_key(r, t) for r, t in zip(rotations, translations, strict=True)]
        missing = [k for k, key in enumerate(keys) if key not in self._described]
        if missing:
            rows = self._describe(rotations[missing], translations[missing])
            for k, row in zip(missing, rows, strict=True):
                self._described[keys[k]] = row
        return np.stack([self._described[key] for key in keys])

    # ------------------------------------------------------------------ per-pose answers

    def _settle(self, pose: Pose, key: bytes) -> Pose | None:
        """The pose settled (with support), or itself when free (without); None: rejected."""
        if key not in self._settled:
            if self.options.require_support:
                settled = settle_pose(
                    self.reference_model, self.object_model, pose, self.support_tolerance
                )
            else:
                settled = pose if is_free(self.reference_model, self.object_model, pose) else None
            self._settled[key] = settled
        return self._settled[key]

    def _is_stable(self, pose: Pose) -> bool:
        key = _key(pose.rotation_matrix, pose.translation)
        if key not in self._stable:
            self._stable[key] = is_stable(self.reference_model, self.object_model, pose)
        return self._stable[key]

    def _touches_as_a_demo(self, pose: Pose) -> bool:
        if self.demo_contacts is None:
            return True
        key = _key(pose.rotation_matrix, pose.translation)
        if key not in self._touches:
            contact = pose_contact(self.reference_model, self.object_model, pose)
            self._touches[key] = self.demo_contacts.matches(contact)
        return self._touches[key]

    def _id(self, pose: Pose) -> int:
        return self._ids.setdefault(_key(pose.rotation_matrix, pose.translation), len(self._ids))

    # ------------------------------------------------------------------ per metric

    def best(self, metric, demos: np.ndarray) -> Placed | None:
        """The best pose under ``metric`` for ``demos`` (their descriptors), as
        `search_pose`'s best with these options (without refinement); None when no pose
        is feasible."""
        walk = _Walk(metric, np.atleast_2d(np.asarray(demos, dtype=float)))
        options = self.options
        pool = max(SETTLED_POOL * options.top, 20) if options.require_support else options.top
        first = max(1, int(options.max_checks * FIRST_CHECKS_SHARE)) if options.rest_poses else None
        found: list[Candidate] = []
        for poses in self.passes:
            loss = losses(metric, poses.descriptors.astype(float), walk.demos)
            found = merge(found, self._feasible(walk, poses, loss, pool, first))
        if self.rest is not None:
            found = self._rest_pass(walk, found, pool)
        if not found and walk.unmatched:
            found = merge([], walk.unmatched)
        if not found:
            return None
        return Placed(found[0].pose, float(found[0].loss), self._id(found[0].pose))

    def _rest_pass(self, walk: _Walk, found: list[Candidate], pool: int) -> list[Candidate]:
        """The rest poses and the leaning poses of the best tilted ones, then the rest poses
        nearby the best found (`search_pose`'s rest pass)."""
        rest = self.rest
        loss = losses(walk.metric, rest.descriptors.astype(float), walk.demos)
        joined, joined_loss = self._with_leaning(walk, rest, loss)
        found = merge(found, self._feasible(walk, joined, joined_loss, pool, at_rest=True))
        if found:
            found = merge(found, self._nearby(walk, found[:NEARBY_SEEDS], pool))
        return found

    def _with_leaning(
        self, walk: _Walk, rest: _Poses, loss: np.ndarray
    ) -> tuple[_Poses, np.ndarray]:
        """The rest poses and the leaning poses of the best tilted ones under the metric
        (`leaning_seeds`), with their losses."""

        def lean(i: int, r: int) -> np.ndarray | None:
            if i not in self._leaning:  # a property of the pose: computed once for all metrics
                self._leaning[i] = lean_pose(
                    self.reference_model, self.object_model, rest.rotations[r], rest.translations[i]
                )
            return self._leaning[i]

        seeds = leaning_seeds(loss, rest.rotation_index, rest.rotations, lean)
        if not seeds:
            return rest, loss
        chosen = [i for i, _ in seeds]
        rotations = rest.rotations[rest.rotation_index[chosen]]
        translations = np.stack([moved for _, moved in seeds])
        leaning = self._posed(rotations, translations)
        lean_loss = losses(walk.metric, leaning.descriptors.astype(float), walk.demos)
        return _joined([rest, leaning]), np.concatenate([loss, lean_loss])

    def _nearby(self, walk: _Walk, seeds: list[Candidate], pool: int) -> list[Candidate]:
        """The feasible poses at rest around ``seeds`` (their rotations, finer x, y)."""
        rotations, moved = nearby_rest_poses(
            self._heights, self.object_model, [c.pose for c in seeds], self._rest_step
        )
        offsets = moved.shape[1]
        moved = moved.reshape(-1, 3)
        index = np.repeat(np.arange(len(seeds)), offsets)
        nearby = self._posed(rotations[index], moved, rotations, index)
        loss = losses(walk.metric, nearby.descriptors.astype(float), walk.demos)
        return self._feasible(walk, nearby, loss, pool, at_rest=True)

    def _posed(
        self,
        poses_rotations: np.ndarray,
        translations: np.ndarray,
        rotations: np.ndarray | None = None,
        index: np.ndarray | None = None,
    ) -> _Poses:
        """Poses found per metric (one rotation each, or ``rotations[index]``), their
        descriptors looked up or computed once."""
        if rotations is None:
            rotations, index = poses_rotations, np.arange(len(poses_rotations))
        poses = _Poses(
            rotations, index, translations, self._descriptors(poses_rotations, translations)
        )
        poses.allowed = self._allowed(poses)
        return poses

    def _feasible(
        self,
        walk: _Walk,
        poses: _Poses,
        loss: np.ndarray,
        count: int,
        checks: int | None = None,
        at_rest: bool = False,
    ) -> list[Candidate]:
        """`search_pose`'s walk: the first ``count`` feasible poses by ``loss`` (at most
        ``checks`` poses, default ``max_checks``), those that touch as no demo did kept
        aside (``walk.unmatched``), rescored at their settled poses with support."""
        options = self.options
        loss = np.where(poses.allowed, loss, np.inf)
        found: list[Candidate] = []
        checked = 0
        most = int(options.max_checks if checks is None else checks)
        for i in np.argsort(loss, kind="stable"):
            if not np.isfinite(loss[i]) or checked >= most:
                break
            checked += 1
            rotation, translation = poses.rotations[poses.rotation_index[i]], poses.translations[i]
            pose = Pose.from_rotation_matrix(rotation, translation)
            full = len(walk.unmatched) >= options.top
            if at_rest and full and not self._touches_as_a_demo(pose):
                continue  # settling moves it by millimetres at most
            settled = self._settle(pose, _key(rotation, translation))
            if settled is None:
                continue
            if options.require_support:
                if any(same_pose(settled, c.pose) for c in found):
                    continue
                touches = self._touches_as_a_demo(settled)
                if not (touches or len(walk.unmatched) < options.top):
                    continue
                if options.require_stable and not self._is_stable(settled):
                    continue
            else:
                touches = self._touches_as_a_demo(settled)
            if not touches:
                if len(walk.unmatched) < options.top:
                    walk.unmatched.append(Candidate(settled, float(loss[i]), True))
                continue
            found.append(Candidate(settled, float(loss[i]), True))
            if len(found) >= count:
                break
        if options.require_support and found:
            rots = np.stack([c.pose.rotation_matrix for c in found])
            trans = np.stack([c.pose.translation for c in found])
            rescored = losses(walk.metric, self._descriptors(rots, trans).astype(float), walk.demos)
            found = sorted(
                (Candidate(c.pose, float(v), True) for c, v in zip(found, rescored, strict=True)),
                key=lambda c: c.loss,
            )
        return found


def _joined(parts: list[_Poses]) -> _Poses:
    """Several pose sets as one: the rotations concatenated, their indices shifted."""
    offsets = np.cumsum([0] + [len(p.rotations) for p in parts[:-1]])
    return _Poses(
        rotations=np.concatenate([p.rotations for p in parts]),
        rotation_index=np.concatenate(
            [p.rotation_index + o for p, o in zip(parts, offsets, strict=True)]
        ),
        translations=np.concatenate([p.translations for p in parts]),
        descriptors=np.concatenate([p.descriptors for p in parts]),
        allowed=np.concatenate([p.allowed for p in parts]),
    )
