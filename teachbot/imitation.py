"""Sample-based pose search: where to put a new object so that a relation holds.

Paper §6.2 and DESIGN.md §7.  The reference object stays at the origin with identity
rotation (gravity-aligned, standing on the table z = 0); the object's pose is searched over
a grid of translations × a set of rotations.  Every pose gets the loss of paper eq. 2, the
smallest metric distance between its descriptor and any demonstration's descriptor; poses
are then taken in order of loss and checked for feasibility until enough feasible ones are
found.

Descriptors are computed rotation by rotation, in slabs of translations (the descriptor
kernel shares the per-rotation products across the translations of one call); between
slabs the search reports progress and honours a cancel event.
"""

from __future__ import annotations

import math
import os
import threading
import time
import weakref
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import Delaunay, QhullError
from scipy.spatial.transform import Rotation

from teachbot.descriptor import DEFAULT_PRESET, Preset, describe_poses, get_preset
from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF, ObjectModel, Pose, in_collision, tilt_degrees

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

# How far below the table plane (m) the object's lowest vertex may reach: rounding only.
TABLE_TOLERANCE = 1e-4
# Translations per descriptor call: small enough for prompt progress and cancel, large
# enough that the kernel's per-rotation work is shared by many poses.
DEFAULT_CHUNK = 1024
# Feasibility checks per search at most (each costs a collision query, more with support).
DEFAULT_MAX_CHECKS = 5000
# `grid_for` may grow the default grid's translation count by at most this factor.
MAX_GRID_GROWTH = 3
# Settling a pose onto its support (require_support): the gap left above a contact (m),
# the step of the downward march and the bisections that find the contact.
SETTLE_CLEARANCE = 0.001
_SETTLE_STEP = 0.005
_SETTLE_BISECTIONS = 10
_SETTLED_POOL = 4  # × top: poses settled and rescored before the best are kept
# Mesh vertices (`foot_rests`) or surface samples (`is_stable`) this close (m) to the table
# touch it; vertices this close to the reference touch it too.
CONTACT_TOLERANCE = 0.003
# Object surface samples this close (m) to the reference's samples touch it (`is_stable`).
LEAN_TOLERANCE = 0.006
# With demo tilts (`search_pose`): a pose's tilt from upright must be this close (degrees)
# to some demo's.  The synthetic set's objects stand at 0–6°, lean at 13–72° and lie at
# 84–95°: within 10° a lying lid (90°) stays apart from demos of leaning ones.
TILT_TOLERANCE = 10.0


# --------------------------------------------------------------------------- the grid


@dataclass(frozen=True)
class Grid:
    """An axis-aligned grid of object translations (m), bounds inclusive, through the origin.

    The released code's default: x, y ∈ [−0.20, 0.20], z ∈ [0, 0.20], step 0.02
    (21 × 21 × 11 = 4,851 translations).
    """

    x: tuple[float, float] = (-0.20, 0.20)
    y: tuple[float, float] = (-0.20, 0.20)
    z: tuple[float, float] = (0.0, 0.20)
    step: float = 0.02

    def __post_init__(self) -> None:
        values = [*self.x, *self.y, *self.z, self.step]
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"grid bounds and step must be finite, got {self}")
        if not self.step > 0:
            raise InputError(f"grid step must be positive, got {self.step}")
        for axis, (lo, hi) in zip("xyz", (self.x, self.y, self.z), strict=True):
            if hi < lo:
                raise InputError(f"grid {axis} range is empty: [{lo}, {hi}]")

    def axis(self, bounds: tuple[float, float]) -> np.ndarray:
        """The grid's values within ``bounds``: multiples of the step when the range holds
        0, the reference's origin (so the poses straight above its centre are on the grid
        whatever the step), else ``lo`` plus multiples of it."""
        lo, hi = bounds
        anchor = 0.0 if lo <= 0.0 <= hi else lo
        first = math.ceil((lo - anchor) / self.step - 1e-6)
        last = math.floor((hi - anchor) / self.step + 1e-6)
        return anchor + self.step * np.arange(first, last + 1)

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(len(self.axis(b)) for b in (self.x, self.y, self.z))  # type: ignore[return-value]

    def translations(self) -> np.ndarray:
        """(T, 3) translations, x slowest and z fastest."""
        xs, ys, zs = (self.axis(b) for b in (self.x, self.y, self.z))
        grid = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1)
        return grid.reshape(-1, 3)

    def scaled(self, factor: float, centre_xy: Sequence[float] = (0.0, 0.0)) -> Grid:
        """The grid stretched by ``factor`` (bounds and step alike) around ``centre_xy``."""
        cx, cy = (float(c) for c in centre_xy)
        return Grid(
            x=(cx + self.x[0] * factor, cx + self.x[1] * factor),
            y=(cy + self.y[0] * factor, cy + self.y[1] * factor),
            z=(self.z[0] * factor, self.z[1] * factor),
            step=self.step * factor,
        )


DEFAULT_GRID = Grid()


def grid_for(
    reference_model: ObjectModel, object_model: ObjectModel, base: Grid = DEFAULT_GRID
) -> Grid:
    """The search grid for two objects: ``base``, grown when the objects need more room.

    The object may sit anywhere within its own largest extent of the reference's bounding
    box (beside it, on top of it): each bound of ``base`` is pushed out to cover that.  The
    step stays ``base.step`` unless the grown grid holds more than `MAX_GRID_GROWTH` times
    ``base``'s translations; then it grows just enough to stay within that.
    """
    bounds = reference_model.bounds
    reach = float(np.max(object_model.extents))
    x = (min(base.x[0], bounds[0, 0] - reach), max(base.x[1], bounds[1, 0] + reach))
    y = (min(base.y[0], bounds[0, 1] - reach), max(base.y[1], bounds[1, 1] + reach))
    z = (base.z[0], max(base.z[1], bounds[1, 2] + reach))
    grown = Grid(x=x, y=y, z=z, step=base.step)
    limit = MAX_GRID_GROWTH * int(np.prod(base.shape))
    count = int(np.prod(grown.shape))
    if count > limit:
        grown = Grid(x=x, y=y, z=z, step=base.step * (count / limit) ** (1 / 3))
    return grown


def search_rotations(count: int = 10, seed: int = 0) -> np.ndarray:
    """(count, 3, 3) rotations: identity, 90° about x, then seeded uniform random ones."""
    if count < 1:
        raise InputError(f"the number of rotations must be at least 1, got {count}")
    fixed = [np.eye(3), Rotation.from_euler("x", 90, degrees=True).as_matrix()][:count]
    extra = count - len(fixed)
    if extra:
        rng = np.random.default_rng(seed)
        fixed += list(Rotation.random(extra, random_state=rng).as_matrix())
    return np.asarray(fixed)


def upright_rotations(yaws: int, tilts: Sequence[float] = (0.0, 90.0)) -> np.ndarray:
    """(len(tilts) × yaws, 3, 3) rotations: each tilt (degrees) about x, turned about the
    vertical by k · 180° / ``yaws`` (k = 0 … yaws − 1).  The default tilts stand the object
    up and lay it on its side."""
    if yaws < 1:
        raise InputError(f"the number of upright yaws must be at least 1, got {yaws}")
    turns = Rotation.from_euler(
        "z", (np.arange(yaws) * 180.0 / yaws)[:, None], degrees=True
    ).as_matrix()
    return np.concatenate(
        [turns @ Rotation.from_euler("x", tilt, degrees=True).as_matrix() for tilt in tilts]
    )


def check_tilts(demo_tilts: Sequence[float]) -> np.ndarray:
    """The demo tilts as a (D,) array of degrees in [0, 180]; `InputError` otherwise."""
    tilts = np.asarray(demo_tilts, dtype=float).reshape(-1)
    if len(tilts) == 0:
        raise InputError("demo tilts: at least one is needed")
    if not np.all(np.isfinite(tilts)) or tilts.min() < 0.0 or tilts.max() > 180.0:
        raise InputError("demo tilts must be finite angles in degrees within [0, 180]")
    return tilts


def tilt_matches(
    rotations: np.ndarray, demo_tilts: np.ndarray, tolerance: float = TILT_TOLERANCE
) -> np.ndarray:
    """(R,) bool: whether each rotation's tilt is within ``tolerance`` (°) of a demo's."""
    tilts = tilt_degrees(rotations)
    return np.min(np.abs(tilts[:, None] - np.asarray(demo_tilts)[None, :]), axis=1) <= tolerance


def tilt_representatives(
    demo_tilts: np.ndarray,
    covered: Sequence[float] = (),
    tolerance: float = TILT_TOLERANCE,
) -> list[float]:
    """A few tilts (°) that, with ``covered``, come within ``tolerance`` of every demo tilt.

    Greedy over the sorted demo tilts: a demo not yet within ``tolerance`` of a chosen tilt
    opens a group of demos spanning ``tolerance``, represented by its median.
    """
    chosen = [float(t) for t in covered]
    for tilt in np.sort(demo_tilts):
        if chosen and min(abs(tilt - c) for c in chosen) <= tolerance:
            continue
        group = demo_tilts[(demo_tilts >= tilt) & (demo_tilts <= tilt + tolerance)]
        chosen.append(float(np.median(group)))
    return chosen[len(covered) :]


# --------------------------------------------------------------------------- results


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
        The translation grid used (None when explicit translations were given).
    timings : dict
        Seconds per stage: ``descriptors``, ``grid``, ``feasibility``, ``upright``, ``refine``.
    """

    poses: list[Candidate]
    evaluated: int
    seconds: float
    cancelled: bool = False
    checked: int = 0
    grid: Grid | None = None
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def best(self) -> Candidate | None:
        return self.poses[0] if self.poses else None

    def to_json(self) -> dict:
        return {
            "poses": [c.to_json() for c in self.poses],
            "evaluated": int(self.evaluated),
            "seconds": float(self.seconds),
            "cancelled": self.cancelled,
        }


# --------------------------------------------------------------------------- checks


def check_inputs(demo_descriptors: np.ndarray, metric, preset: Preset) -> np.ndarray:
    """Validate demo descriptors against the preset and the metric; return them as (D, K).

    Raises
    ------
    InputError
        No demos, descriptors of another length than the preset's, or a metric fitted for
        other descriptor blocks.
    """
    demos = np.asarray(demo_descriptors, dtype=float)
    if demos.ndim == 1:
        demos = demos[None]
    if demos.ndim != 2 or len(demos) == 0:
        raise InputError("pose search needs at least one demonstration descriptor")
    if demos.shape[1] != preset.size:
        raise InputError(
            f"demo descriptors have {demos.shape[1]} values but preset "
            f"'{preset.name}' has {preset.size}"
        )
    if not np.all(np.isfinite(demos)):
        raise InputError("demo descriptors hold non-finite values")
    blocks = getattr(metric, "block_sizes", None)
    if blocks is not None and tuple(int(b) for b in blocks) != tuple(preset.block_sizes):
        raise InputError(
            f"the metric was fitted for descriptor blocks {tuple(blocks)} but preset "
            f"'{preset.name}' has {preset.block_sizes}: describe the demos with the metric's preset"
        )
    return demos


def _lowest_offsets(model: ObjectModel, rotations: np.ndarray) -> np.ndarray:
    """Per rotation, the lowest z of the rotated mesh (before translation)."""
    vertices = np.asarray(model.mesh.vertices, dtype=float)
    return np.min(np.einsum("rj,vj->rv", rotations[:, 2, :], vertices), axis=1)


def _contains_any(
    container: ObjectModel, pose_container: Pose, other: ObjectModel, pose_other: Pose
) -> bool:
    """True when a vertex of ``other`` lies inside the closed mesh of ``container``.

    Mesh–mesh collision tests only surfaces: a small object entirely inside a closed box
    is not a collision for fcl.  One vertex suffices when the surfaces do not intersect.
    """
    mesh = container.mesh
    if not mesh.is_watertight:
        return False
    point = pose_other.apply(np.asarray(other.mesh.vertices[:1], dtype=float))
    local = pose_container.inverse().apply(point)
    return bool(mesh.contains(local)[0])


def _lowest(model: ObjectModel, pose: Pose) -> float:
    return float(pose.apply(model.mesh.vertices)[:, 2].min())


def _free(reference_model: ObjectModel, object_model: ObjectModel, pose: Pose) -> bool:
    """Not below the table, not intersecting the reference, neither inside the other."""
    origin = Pose()
    if _lowest(object_model, pose) < -TABLE_TOLERANCE:
        return False
    if in_collision(reference_model, origin, object_model, pose):
        return False
    return not (
        _contains_any(reference_model, origin, object_model, pose)
        or _contains_any(object_model, pose, reference_model, origin)
    )


def settle_pose(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    max_drop: float,
    clearance: float = SETTLE_CLEARANCE,
) -> Pose | None:
    """Lower the object straight down until it rests on the reference or on the table.

    The object keeps its rotation and x, y.  It stops ``clearance`` (m) above the first
    contact with the reference (surface contact counts as collision), or with its lowest
    point on the table z = 0.  It rests only when its lowest point is what touches
    (`foot_rests`): a tilted object caught by its side on the reference's edge, its foot
    in the air, would slide on down.

    Returns
    -------
    Pose or None
        The resting pose, or None when the pose is not free to begin with, the object
        would have to fall farther than ``max_drop`` (m) (it floats), or it would not stay
        where the drop stops it (its foot does not rest).
    """
    if not _free(reference_model, object_model, pose):
        return None
    rotation = pose.rotation_matrix
    x, y, z = pose.translation
    to_table = max(0.0, _lowest(object_model, pose))
    limit = min(max_drop, to_table)

    def dropped(amount: float) -> Pose:
        return Pose.from_rotation_matrix(rotation, [x, y, z - amount])

    def collides(amount: float) -> bool:
        return in_collision(reference_model, Pose(), object_model, dropped(amount))

    step = max(min(_SETTLE_STEP, limit / 2), 1e-6)
    free = 0.0
    while free < limit:
        nxt = min(free + step, limit)
        if collides(nxt):
            blocked = nxt
            for _ in range(_SETTLE_BISECTIONS):
                middle = 0.5 * (free + blocked)
                if collides(middle):
                    blocked = middle
                else:
                    free = middle
            resting = dropped(max(free - clearance, 0.0))
            return resting if foot_rests(reference_model, object_model, resting) else None
        free = nxt
    if to_table <= max_drop:
        return dropped(to_table)
    return None


def foot_rests(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    tolerance: float = CONTACT_TOLERANCE,
) -> bool:
    """Whether the object's lowest part touches the table or the reference.

    The lowest part: the mesh vertices within ``tolerance`` (m) of the lowest one.  An
    object held up only by a contact higher up (a box caught by its side on a drawer's
    edge, its foot in the air) does not rest: it would slide until its foot meets
    something, and the pose it would end in is not this one.
    """
    vertices = pose.apply(object_model.mesh.vertices)
    lowest = float(vertices[:, 2].min())
    if lowest <= tolerance:
        return True
    import trimesh

    foot = vertices[vertices[:, 2] <= lowest + tolerance]
    _, gap, _ = trimesh.proximity.closest_point(reference_model.mesh, foot)
    return bool(np.min(gap) <= tolerance + SETTLE_CLEARANCE)


_CENTRES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _centre_of_mass(model: ObjectModel) -> np.ndarray:
    """Centre of mass of a solid mesh (its surface centroid when it is not watertight)."""
    centre = _CENTRES.get(model)
    if centre is None:
        mesh = model.mesh
        centre = np.asarray(mesh.center_mass if mesh.is_watertight else mesh.centroid, dtype=float)
        _CENTRES[model] = centre
    return centre


_STABILITY_SAMPLES = 4000  # object surface samples the stability test looks at


def support_points(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    tolerance: float = CONTACT_TOLERANCE,
) -> np.ndarray:
    """(S, 3) points where the posed object touches the table or the reference.

    On the table: the object's surface samples within ``tolerance`` (m) of z = 0.  On the
    reference: for each object sample within `LEAN_TOLERANCE` of the reference's surface
    samples (a settled pose rests a millimetre above its first contact, a leaning one may
    stand a few off its second, and samples lie a few apart), the nearest reference sample,
    so that the support ends at the reference's edges however far the object overhangs
    them.  Surface samples, not mesh vertices: a bottle's side on a rim has no vertex there.
    """
    points = pose.apply(object_model.points[:_STABILITY_SAMPLES])
    contacts = [points[points[:, 2] <= tolerance]]
    bounds = reference_model.bounds
    near = np.all(
        (points >= bounds[0] - LEAN_TOLERANCE) & (points <= bounds[1] + LEAN_TOLERANCE), axis=1
    )
    if near.any():
        gap, index = reference_model.surface_tree.query(
            points[near], k=1, distance_upper_bound=LEAN_TOLERANCE
        )
        contacts.append(reference_model.points[np.unique(index[np.isfinite(gap)])])
    return np.concatenate(contacts)


def is_stable(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    tolerance: float = CONTACT_TOLERANCE,
) -> bool:
    """Whether the resting object stays put: its centre of mass is over its support.

    The support is `support_points` (table contacts and contacts with the reference, on
    whatever side: an object leaning on the reference is held up by it); the object is
    stable when the vertical line through its centre of mass crosses their convex hull
    (seen from above).  A lid tilted onto one edge in the open, a shaker hanging over a
    box's edge past its centre, or a pose that touches nothing, is not.
    """
    points = support_points(reference_model, object_model, pose, tolerance)[:, :2]
    if len(points) < 3:
        return False
    centre = pose.apply(_centre_of_mass(object_model)[None])[0, :2]
    try:
        return bool(Delaunay(points).find_simplex(centre) >= 0)
    except QhullError:  # all support points on a line
        return False


def is_feasible(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    pose: Pose,
    *,
    require_support: bool = False,
    support_tolerance: float = 0.02,
    require_stable: bool = False,
) -> bool:
    """Whether the object at ``pose`` may stand there next to the reference at the origin.

    Infeasible: the object's lowest point below the table (z < 0), its mesh intersecting
    the reference's (python-fcl; touching counts as collision), one object inside the
    other's closed volume, and with ``require_support`` a floating object (one that would
    fall farther than ``support_tolerance`` (m) before resting on the reference or the
    table), and with ``require_stable`` too one that would tip over once resting
    (`is_stable`).
    """
    if require_support:
        settled = settle_pose(reference_model, object_model, pose, support_tolerance)
        if settled is None:
            return False
        return not require_stable or is_stable(reference_model, object_model, settled)
    return _free(reference_model, object_model, pose)


# --------------------------------------------------------------------------- evaluation


def _kernel_is_parallel() -> bool:
    """True when `describe_poses` runs the compiled kernel (it parallelises over poses itself)."""
    import importlib.util

    return importlib.util.find_spec("teachbot._descriptor_kernel") is not None


def _losses(metric, descriptors: np.ndarray, demos: np.ndarray) -> np.ndarray:
    """Paper eq. 2: the smallest metric distance to any demonstration."""
    return np.asarray(metric.pairwise(descriptors, demos), dtype=float).min(axis=1)


@dataclass
class _Evaluation:
    rotation_index: np.ndarray  # (P,) into the rotation set
    translations: np.ndarray  # (P, 3)
    loss: np.ndarray  # (P,), inf where not evaluated
    evaluated: int
    cancelled: bool
    seconds_descriptors: float = 0.0


def _evaluate(
    demos: np.ndarray,
    metric,
    reference_points: np.ndarray,
    object_points: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    preset: Preset,
    *,
    chunk: int,
    workers: int,
    progress: Progress | None,
    cancel: threading.Event | None,
    done_before: int = 0,
    total: int | None = None,
) -> _Evaluation:
    """Losses of every (rotation, translation) pair, rotation-major, in chunks."""
    n_rot, n_trans = len(rotations), len(translations)
    total = n_rot * n_trans if total is None else total
    jobs = [(r, s, min(s + chunk, n_trans)) for r in range(n_rot) for s in range(0, n_trans, chunk)]
    loss = np.full(n_rot * n_trans, np.inf)
    lock = threading.Lock()
    state = {"done": done_before, "evaluated": 0, "seconds": 0.0}

    def run(job: tuple[int, int, int]) -> None:
        r, start, stop = job
        if cancel is not None and cancel.is_set():
            return
        count = stop - start
        began = time.perf_counter()
        rot = np.broadcast_to(rotations[r], (count, 3, 3))
        desc = describe_poses(
            reference_points, object_points, rot, translations[start:stop], preset
        )
        seconds = time.perf_counter() - began
        loss[r * n_trans + start : r * n_trans + stop] = _losses(metric, desc, demos)
        with lock:
            state["done"] += count
            state["evaluated"] += count
            state["seconds"] += seconds
            done = state["done"]
        if progress is not None:
            progress(done, total)

    if workers <= 1 or len(jobs) == 1:
        for job in jobs:
            run(job)
    else:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(run, jobs))
    return _Evaluation(
        rotation_index=np.repeat(np.arange(n_rot), n_trans),
        translations=np.tile(translations, (n_rot, 1)),
        loss=loss,
        evaluated=state["evaluated"],
        cancelled=bool(cancel is not None and cancel.is_set()),
        seconds_descriptors=state["seconds"],
    )


def _pose(rotation: np.ndarray, translation: np.ndarray) -> Pose:
    return Pose.from_rotation_matrix(rotation, translation)


def _select_feasible(
    order: np.ndarray,
    loss: np.ndarray,
    rotations: np.ndarray,
    rotation_index: np.ndarray,
    translations: np.ndarray,
    reference_model: ObjectModel,
    object_model: ObjectModel,
    top: int,
    require_support: bool,
    support_tolerance: float,
    max_checks: int = 1 << 62,
    cancel: threading.Event | None = None,
    require_stable: bool = False,
    stage: Stage | None = None,
) -> tuple[list[Candidate], int]:
    """Walk poses in order of loss; keep the first ``top`` feasible ones.

    With ``require_support`` each pose is settled onto its support first (`settle_pose`);
    the kept pose is the settled one (its loss is still the grid pose's: see `_rescore`).
    """
    found: list[Candidate] = []
    checked = 0
    limit = min(int(max_checks), int(np.isfinite(loss).sum()))
    for i in order:
        if not np.isfinite(loss[i]) or checked >= max_checks:
            break
        # Every pose: settling and the stability test take ~10 ms each, so a cancel
        # is seen within one check.
        if cancel is not None and cancel.is_set():
            break
        if stage is not None:
            stage(SearchStage("feasible", checked, limit, len(found), top))
        checked += 1
        pose = _pose(rotations[rotation_index[i]], translations[i])
        if require_support:
            pose = settle_pose(reference_model, object_model, pose, support_tolerance)
            if pose is None or any(_same_pose(pose, c.pose) for c in found):
                continue
            if require_stable and not is_stable(reference_model, object_model, pose):
                continue
        elif not _free(reference_model, object_model, pose):
            continue
        found.append(Candidate(pose, float(loss[i]), True))
        if len(found) >= top:
            break
    return found, checked


def _same_pose(a: Pose, b: Pose) -> bool:
    return bool(
        np.allclose(a.translation, b.translation, atol=1e-4)
        and np.allclose(a.rotation_matrix, b.rotation_matrix, atol=1e-6)
    )


def _rescore(
    candidates: list[Candidate],
    demos: np.ndarray,
    metric,
    reference_points: np.ndarray,
    object_points: np.ndarray,
    preset: Preset,
) -> list[Candidate]:
    """The candidates with their losses recomputed at their (settled) poses, best first."""
    if not candidates:
        return candidates
    rots = np.stack([c.pose.rotation_matrix for c in candidates])
    trans = np.stack([c.pose.translation for c in candidates])
    losses = _losses(
        metric, describe_poses(reference_points, object_points, rots, trans, preset), demos
    )
    rescored = [
        Candidate(c.pose, float(v), c.collision_free)
        for c, v in zip(candidates, losses, strict=True)
    ]
    return sorted(rescored, key=lambda c: c.loss)


# Local refinement: around each of the best grid poses, a local grid of half the step
# (5 × 5 × 5 offsets spanning ± one step) × the pose's rotation and a few small tilts of
# it, in two rounds, the second around the first's winners at half the spacing again.
_REFINE_SEEDS = 5
_REFINE_OFFSETS = 5
_REFINE_TILTS = 4
_REFINE_TILT_DEGREES = 10.0
_REFINE_ROUNDS = 2


def _refine_poses_per_round(seeds: int) -> int:
    return seeds * (1 + _REFINE_TILTS) * _REFINE_OFFSETS**3


def _refine(
    seeds: list[Candidate],
    step: float,
    demos: np.ndarray,
    metric,
    reference_points: np.ndarray,
    object_points: np.ndarray,
    preset: Preset,
    rng: np.random.Generator,
    *,
    chunk: int,
    workers: int,
    progress: Progress | None,
    cancel: threading.Event | None,
    done_before: int,
    total: int,
) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], int, int]:
    """Evaluate local grids around ``seeds``; return per-seed (rotations, translations, loss)."""
    spacing = step / 2
    batches = []
    evaluated = 0
    done = done_before
    current = [(c.pose.rotation_matrix, c.pose.translation) for c in seeds]
    for _ in range(_REFINE_ROUNDS):
        offsets_1d = spacing * (np.arange(_REFINE_OFFSETS) - _REFINE_OFFSETS // 2)
        offsets = np.stack(
            np.meshgrid(offsets_1d, offsets_1d, offsets_1d, indexing="ij"), -1
        ).reshape(-1, 3)
        next_round = []
        for rotation, translation in current:
            tilts = Rotation.from_rotvec(
                rng.normal(size=(_REFINE_TILTS, 3))
                * np.deg2rad(_REFINE_TILT_DEGREES)
                / math.sqrt(3)
            ).as_matrix()
            rots = np.concatenate([rotation[None], tilts @ rotation], axis=0)
            trans = translation + offsets
            ev = _evaluate(
                demos,
                metric,
                reference_points,
                object_points,
                rots,
                trans,
                preset,
                chunk=chunk,
                workers=workers,
                progress=progress,
                cancel=cancel,
                done_before=done,
                total=total,
            )
            done += len(rots) * len(trans)
            evaluated += ev.evaluated
            batches.append((rots[ev.rotation_index], ev.translations, ev.loss))
            best = int(np.argmin(ev.loss))
            next_round.append((rots[ev.rotation_index[best]], ev.translations[best]))
            if ev.cancelled:
                return batches, evaluated, done
        current = next_round
        spacing /= 2
    return batches, evaluated, done


# --------------------------------------------------------------------------- the search


def search_pose(
    demo_descriptors: np.ndarray,
    metric,
    reference_model: ObjectModel,
    object_model: ObjectModel,
    *,
    preset: str | Preset = DEFAULT_PRESET,
    leaf: float = DEFAULT_LEAF,
    grid: Grid | np.ndarray | None = None,
    rotations: int | np.ndarray = 10,
    seed: int = 0,
    top: int = 5,
    refine: bool = False,
    upright_yaws: int = 0,
    require_support: bool = False,
    support_tolerance: float | None = None,
    require_stable: bool = False,
    demo_tilts: Sequence[float] | None = None,
    tilt_tolerance: float = TILT_TOLERANCE,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    workers: int | None = None,
    chunk: int = DEFAULT_CHUNK,
    max_checks: int = DEFAULT_MAX_CHECKS,
    stage: Stage | None = None,
) -> SearchResult:
    """Find poses of the object that imitate the demonstrations (paper §6.2).

    The reference object is fixed at the origin with identity rotation; the object's pose
    is searched over ``grid`` × ``rotations``.  Each pose's loss is the smallest metric
    distance between its descriptor and any demo descriptor (paper eq. 2).  Poses are then
    taken in order of loss and kept when feasible, until ``top`` are found.  A pose is
    infeasible when the object's lowest point lies below the table (z < 0), when it
    collides with the reference (python-fcl mesh check; touching counts as collision), when
    one object lies inside the other's closed volume, and with ``require_support`` when it
    floats: each pose is then lowered straight down onto the reference or the table
    (`settle_pose`; rejected when that is farther than ``support_tolerance``) and reported
    with the loss of the settled pose; ``require_stable`` also rejects settled poses that
    would tip over (`is_stable`).  With ``demo_tilts`` only poses that tilt the object as
    some demo tilted its object are kept.

    Parameters
    ----------
    demo_descriptors : (D, K) array
        Descriptors of the demonstrations, computed with ``preset`` and ``leaf``.
    metric
        Any teachbot metric (``pairwise(A, B)``; ``block_sizes`` is checked when set).
    reference_model, object_model : ObjectModel
    preset : str or Preset
    leaf : float
        Voxel leaf (m) of the clouds the descriptor sees.
    grid : Grid, (T, 3) array of translations, or None
        None: the default grid (x, y ∈ [−0.20, 0.20], z ∈ [0, 0.20], step 0.02 m), scaled
        up when the objects are larger (`grid_for`).
    rotations : int or (R, 3, 3) array
        How many rotations (identity, 90° about x, then uniform random, seeded) or the
        rotations themselves.
    seed : int
        Seed of the random rotations and of the refinement: same seed, same result.
    top : int
        How many feasible poses to return.
    refine : bool
        Refine around the best grid poses with two rounds of finer local grids (half, then
        a quarter of the grid step) that also tilt the rotation by a few degrees.
    upright_yaws : int
        0 (the paper's search): the grid × ``rotations`` only.  Otherwise a second pass
        over gravity-aligned rotations (`upright_rotations`: standing and lying on its side,
        each at this many yaws over a half turn) on a grid of half the step (same bounds;
        explicit translations are reused as they are); its feasible poses join the first
        pass's by loss.  The random rotations are mostly tilted and the grid step is coarse
        next to small tops and corners: this adds the upright placements most relations
        use, at finer spacing.
    require_support : bool
        Settle poses onto their support; reject floating ones and those whose foot would
        not rest where the drop stops them (`settle_pose`).
    support_tolerance : float, optional
        Largest gap (m) that still counts as resting; default: the grid step.
    require_stable : bool
        With ``require_support``: also reject poses whose centre of mass is not over their
        support points (leaning on the reference counts as supported).
    demo_tilts : sequence of float, optional
        Each demo's object tilt from upright (degrees, `teachbot.scene.Scene.object_tilt`).
        Given: a pose is kept only when its tilt is within ``tilt_tolerance`` of one of
        them (rotations at other tilts are not even described), and the rotation sets
        gain tilts that cover every demo's (the grid's: one rotation per uncovered group
        of demo tilts; the upright pass: its yaws at each group's tilt instead of standing
        and lying).  The descriptor sees the object's orientation only faintly, so a
        metric may rank a lying bottle closest to demos of bottles standing next to a box;
        the demos say how the object was held.  Assumes objects are modelled upright, as
        the grid's identity rotation does.
    tilt_tolerance : float
        Degrees (see ``demo_tilts``).
    progress : callable(done, total), optional
        Called after each chunk of poses (from worker threads); ``done`` reaches ``total``.
    cancel : threading.Event, optional
        Checked between chunks and before each feasibility check; when set, the search
        stops and returns the best feasible poses among those evaluated so far, with
        ``cancelled=True``.
    stage : callable(SearchStage), optional
        Told which phase the search is in and how far it got (from the search's threads):
        at the start of each describing phase and before each pose of a feasibility walk,
        so a watcher sees the phases after the last described pose too.
    workers : int, optional
        Threads over chunks of translations; default: 1 when the descriptor kernel
        parallelises itself (numba), else the number of cores.
    chunk : int
        Translations per descriptor call.
    max_checks : int
        At most this many poses are checked for feasibility (in order of loss); the walk
        also stops when ``cancel`` is set.

    Returns
    -------
    SearchResult

    Raises
    ------
    InputError
        No demos, descriptors of the wrong length, a metric fitted for other descriptor
        blocks, an empty grid, ``top`` < 1, demo tilts outside [0°, 180°] or not one per
        demo, a negative ``tilt_tolerance``.
    """
    started = time.perf_counter()
    preset = get_preset(preset)
    demos = check_inputs(demo_descriptors, metric, preset)
    if top < 1:
        raise InputError(f"top must be at least 1, got {top}")
    if not leaf > 0:
        raise InputError(f"leaf must be positive, got {leaf}")
    if chunk < 1:
        raise InputError(f"chunk must be at least 1, got {chunk}")
    if upright_yaws < 0:
        raise InputError(f"upright_yaws must be 0 or more, got {upright_yaws}")

    used_grid: Grid | None
    if grid is None:
        used_grid = grid_for(reference_model, object_model)
        translations = used_grid.translations()
    elif isinstance(grid, Grid):
        used_grid = grid
        translations = grid.translations()
    else:
        used_grid = None
        translations = np.asarray(grid, dtype=float).reshape(-1, 3)
    if len(translations) == 0:
        raise InputError("the search grid holds no translations")
    if not np.all(np.isfinite(translations)):
        raise InputError("the search grid holds non-finite translations")
    step = used_grid.step if used_grid is not None else _spacing(translations)
    tolerance = step * 1.01 if support_tolerance is None else float(support_tolerance)

    rots = (
        search_rotations(rotations, seed)
        if isinstance(rotations, int)
        else np.asarray(rotations, float)
    )
    if rots.ndim != 3 or rots.shape[1:] != (3, 3) or len(rots) == 0:
        raise InputError(f"rotations must be a count or an (R, 3, 3) array, got shape {rots.shape}")
    tilts = None
    upright_tilts: Sequence[float] = (0.0, 90.0)
    if demo_tilts is not None:
        tilts = check_tilts(demo_tilts)
        if len(tilts) != len(demos):
            raise InputError(f"{len(tilts)} demo tilts for {len(demos)} demos")
        if not tilt_tolerance >= 0:
            raise InputError(f"tilt_tolerance must be 0 or more, got {tilt_tolerance}")
        # Poses at other tilts would be dropped anyway: do not describe them at all.
        rots = rots[tilt_matches(rots, tilts, tilt_tolerance)]
        extra = tilt_representatives(tilts, list(tilt_degrees(rots)), tilt_tolerance)
        if extra:
            rots = np.concatenate([rots, upright_rotations(1, extra)])
        standard = [t for t in upright_tilts if np.min(np.abs(tilts - t)) <= tilt_tolerance]
        upright_tilts = standard + tilt_representatives(tilts, standard, tilt_tolerance)
    if workers is None:
        workers = 1 if _kernel_is_parallel() else max(1, os.cpu_count() or 1)

    ref_points = reference_model.downsampled(leaf)
    obj_points = object_model.downsampled(leaf)
    if upright_yaws:
        upright_rots = upright_rotations(upright_yaws, upright_tilts)
        upright_trans = (
            Grid(used_grid.x, used_grid.y, used_grid.z, used_grid.step / 2).translations()
            if used_grid is not None
            else translations
        )
        upright_total = len(upright_rots) * len(upright_trans)
    else:
        upright_total = 0
    grid_total = len(rots) * len(translations) + upright_total
    total = grid_total + (_REFINE_ROUNDS * _refine_poses_per_round(_REFINE_SEEDS) if refine else 0)
    timings: dict[str, float] = {}

    if stage is not None:
        stage(SearchStage("grid", 0, total))
    began = time.perf_counter()
    ev = _evaluate(
        demos,
        metric,
        ref_points,
        obj_points,
        rots,
        translations,
        preset,
        chunk=chunk,
        workers=workers,
        progress=progress,
        cancel=cancel,
        total=total,
    )
    timings["descriptors"] = ev.seconds_descriptors
    timings["grid"] = time.perf_counter() - began

    began = time.perf_counter()
    # Settling changes a pose's loss, so with support more poses are settled and rescored
    # than are returned, and the best settled ones kept.
    pool = max(_SETTLED_POOL * top, 20) if require_support else top
    want = max(pool, _REFINE_SEEDS) if refine and not ev.cancelled else pool

    def feasible(
        loss: np.ndarray,
        rotation_set: np.ndarray,
        rotation_index: np.ndarray,
        candidate_translations: np.ndarray,
        count: int,
    ) -> tuple[list[Candidate], int]:
        """The best ``count`` feasible poses by loss (settled and rescored with support)."""
        # Cheap vectorised pre-filter: poses whose lowest point is below the table.
        lowest = _lowest_offsets(object_model, rotation_set)[rotation_index]
        lowest = lowest + candidate_translations[:, 2]
        loss = np.where(lowest < -TABLE_TOLERANCE, np.inf, loss)
        if tilts is not None:
            matched = tilt_matches(rotation_set, tilts, tilt_tolerance)[rotation_index]
            loss = np.where(matched, loss, np.inf)
        chosen, checks = _select_feasible(
            np.argsort(loss, kind="stable"),
            loss,
            rotation_set,
            rotation_index,
            candidate_translations,
            reference_model,
            object_model,
            count,
            require_support,
            tolerance,
            max_checks,
            cancel,
            require_stable,
            stage,
        )
        if require_support:
            chosen = _rescore(chosen, demos, metric, ref_points, obj_points, preset)
        return chosen, checks

    found, checked = feasible(ev.loss, rots, ev.rotation_index, ev.translations, want)
    timings["feasibility"] = time.perf_counter() - began
    evaluated = ev.evaluated
    cancelled = ev.cancelled or bool(cancel is not None and cancel.is_set())

    if upright_total and not cancelled:
        if stage is not None:
            stage(SearchStage("upright", grid_total - upright_total, total))
        began = time.perf_counter()
        up = _evaluate(
            demos,
            metric,
            ref_points,
            obj_points,
            upright_rots,
            upright_trans,
            preset,
            chunk=chunk,
            workers=workers,
            progress=progress,
            cancel=cancel,
            done_before=grid_total - upright_total,
            total=total,
        )
        evaluated += up.evaluated
        more_found, more = feasible(up.loss, upright_rots, up.rotation_index, up.translations, want)
        checked += more
        found = _merge(found, more_found)
        cancelled = up.cancelled or bool(cancel is not None and cancel.is_set())
        timings["upright"] = time.perf_counter() - began

    if refine and found and not cancelled:
        if stage is not None:
            stage(SearchStage("refine", grid_total, total))
        began = time.perf_counter()
        rng = np.random.default_rng([seed, 1])
        batches, extra, _ = _refine(
            found[:_REFINE_SEEDS],
            step,
            demos,
            metric,
            ref_points,
            obj_points,
            preset,
            rng,
            chunk=chunk,
            workers=workers,
            progress=progress,
            cancel=cancel,
            done_before=grid_total,
            total=total,
        )
        evaluated += extra
        cancelled = bool(cancel is not None and cancel.is_set())
        all_rot = np.concatenate([b[0] for b in batches])
        all_trans = np.concatenate([b[1] for b in batches])
        all_loss = np.concatenate([b[2] for b in batches])
        refined, more = feasible(all_loss, all_rot, np.arange(len(all_rot)), all_trans, pool)
        checked += more
        found = _merge(found, refined)
        timings["refine"] = time.perf_counter() - began
    found = found[:top]
    if progress is not None and not cancelled:
        progress(total, total)
    return SearchResult(
        poses=found,
        evaluated=evaluated,
        seconds=time.perf_counter() - started,
        cancelled=cancelled,
        checked=checked,
        grid=used_grid,
        timings=timings,
    )


def _merge(a: list[Candidate], b: list[Candidate]) -> list[Candidate]:
    """Both lists' candidates, best first, each pose once."""
    merged: list[Candidate] = []
    for candidate in sorted(a + b, key=lambda c: c.loss):
        if not any(_same_pose(candidate.pose, c.pose) for c in merged):
            merged.append(candidate)
    return merged


def _spacing(translations: np.ndarray) -> float:
    """Smallest non-zero coordinate spacing of explicit translations (for the support check)."""
    steps = [np.diff(np.unique(translations[:, i])) for i in range(3)]
    positive = np.concatenate([s[s > 1e-9] for s in steps]) if steps else np.empty(0)
    return float(positive.min()) if len(positive) else DEFAULT_GRID.step


def loss_of_poses(
    demo_descriptors: np.ndarray,
    metric,
    reference_model: ObjectModel,
    object_model: ObjectModel,
    poses: Sequence[Pose],
    preset: str | Preset = DEFAULT_PRESET,
    leaf: float = DEFAULT_LEAF,
) -> np.ndarray:
    """Loss (paper eq. 2) of given object poses, the reference at the origin with identity.

    Parameters
    ----------
    demo_descriptors : (D, K) array
    metric
    reference_model, object_model : ObjectModel
    poses : sequence of Pose
        World poses of the object.
    preset, leaf
        As the demos were described.

    Returns
    -------
    (P,) array: for each pose, the smallest metric distance to any demo.
    """
    preset = get_preset(preset)
    demos = check_inputs(demo_descriptors, metric, preset)
    if len(poses) == 0:
        return np.empty(0)
    return loss_of_descriptors(
        demos, metric, describe_poses_of(reference_model, object_model, poses, preset, leaf)
    )


def describe_poses_of(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    poses: Sequence[Pose],
    preset: str | Preset = DEFAULT_PRESET,
    leaf: float = DEFAULT_LEAF,
) -> np.ndarray:
    """(P, K) descriptors of the object at world ``poses``, the reference at the origin."""
    preset = get_preset(preset)
    if len(poses) == 0:
        return np.empty((0, preset.size))
    rots = np.stack([p.rotation_matrix for p in poses])
    trans = np.stack([p.translation for p in poses])
    return describe_poses(
        reference_model.downsampled(leaf), object_model.downsampled(leaf), rots, trans, preset
    )


def loss_of_descriptors(
    demo_descriptors: np.ndarray, metric, descriptors: np.ndarray
) -> np.ndarray:
    """Paper eq. 2 for descriptors already computed: (P,) smallest distance to any demo."""
    demos = np.atleast_2d(np.asarray(demo_descriptors, dtype=float))
    descriptors = np.atleast_2d(np.asarray(descriptors, dtype=float))
    if len(descriptors) == 0 or descriptors.shape[1] == 0:
        return np.empty(0)
    if descriptors.shape[1] != demos.shape[1]:
        raise InputError(
            f"descriptors have {descriptors.shape[1]} values, the demos {demos.shape[1]}"
        )
    return _losses(metric, descriptors, demos)
