"""Sample-based pose search: where to put a new object so that a relation holds.

Paper §6.2 and DESIGN.md §7.  The reference object stays at the origin with identity
rotation (gravity-aligned, standing on the table z = 0); the object's pose is searched over
a grid of translations × a set of rotations.  Every pose gets the loss of paper eq. 2, the
smallest metric distance between its descriptor and any demonstration's descriptor; poses
are then taken in order of loss and checked for feasibility until enough feasible ones are
found.  Past the paper (`SearchOptions`): an upright pass at finer spacing, refinement,
settling onto a support, stability, and matching the demos' tilts.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence

import numpy as np

from teachbot.descriptor import describe_poses, get_preset
from teachbot.errors import InputError
from teachbot.geometry import ObjectModel, Pose, tilt_degrees
from teachbot.imitation.contact import Contact, DemoContacts, pose_contact
from teachbot.imitation.loss import Evaluation, check_inputs, evaluate, kernel_is_parallel, losses
from teachbot.imitation.options import (
    REFINE_POSES,
    REFINE_SEEDS,
    SearchOptions,
    rest_pose_count,
)
from teachbot.imitation.physics import (
    TABLE_TOLERANCE,
    is_free,
    is_stable,
    lowest_offsets,
    settle_pose,
)
from teachbot.imitation.refine import refine
from teachbot.imitation.rest import (
    NEARBY_OFFSETS,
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
from teachbot.imitation.result import Candidate, SearchResult, merge, same_pose
from teachbot.imitation.rotations import check_tilts, tilt_matches, upright_rotations
from teachbot.imitation.state import Progress, SearchState, Stage

SETTLED_POOL = 4  # × top: poses settled and rescored before the best are kept


def search_pose(
    demo_descriptors: np.ndarray,
    metric,
    reference_model: ObjectModel,
    object_model: ObjectModel,
    options: SearchOptions | None = None,
    *,
    demo_tilts: Sequence[float] | None = None,
    demo_contacts: Sequence[Contact] | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    stage: Stage | None = None,
) -> SearchResult:
    """Find poses of the object that imitate the demonstrations (paper §6.2).

    The reference is fixed at the origin; the object's pose is searched over the grid
    (`SearchOptions.search_grid`) × ``options.rotations``.  A pose's loss is the smallest
    metric distance between its descriptor and a demo's (paper eq. 2).  Poses are taken in
    order of loss and kept when feasible (`is_feasible`; with the support and stability
    options settled and at rest), until ``options.top`` are found.

    Parameters
    ----------
    demo_descriptors : (D, K) array
        Descriptors of the demonstrations, computed with ``options.preset`` and
        ``options.leaf``.
    metric
        Any teachbot metric (``pairwise(A, B)``; ``block_sizes`` is checked when set).
    reference_model, object_model : ObjectModel
    options : SearchOptions, optional
        How to search; default: `SearchOptions.paper()`.
    demo_tilts : sequence of float, optional
        Each demo's object tilt from upright (degrees, `teachbot.scene.Scene.object_tilt`);
        needed, and used, with ``options.match_tilt`` (the descriptor sees orientation only
        faintly; the demos say how the object was held).
    demo_contacts : sequence of Contact, optional
        What each demo's object touched and how (`contact.scene_contact`); used with
        ``options.match_contact`` (``matched`` in the result: whether a pose did as well).
    progress : callable(done, total), optional
        Called after each chunk of poses (from worker threads); ``done`` reaches ``total``.
    cancel : threading.Event, optional
        Checked between chunks, before each feasibility check and within the drop of
        settling (`settle_pose`); when set, the search stops and returns the best feasible
        poses found so far (``cancelled=True``).
    stage : callable(SearchStage), optional
        Told the phase at each describing pass and each pose of a feasibility walk.

    Returns
    -------
    SearchResult

    Raises
    ------
    InputError
        No demos, descriptors of the wrong length, a metric fitted for other descriptor
        blocks, demo tilts outside [0°, 180°] or not one per demo (or missing with
        ``match_tilt``), or a search over the limits of `SearchEstimate.check`.
    """
    started = time.perf_counter()
    options = SearchOptions() if options is None else options
    state = _prepare(
        demo_descriptors, metric, reference_model, object_model, options, demo_tilts, demo_contacts
    )
    _set_demo_contacts(state, demo_contacts)
    state.progress, state.cancel, state.stage = progress, cancel, stage
    found = _passes(state)
    cancelled = state.cancelled()
    if progress is not None and not cancelled:
        progress(state.total, state.total)
    return SearchResult(
        poses=found[: options.top],
        evaluated=state.evaluated,
        seconds=time.perf_counter() - started,
        cancelled=cancelled,
        checked=state.checked,
        grid=state.grid,
        timings=state.timings,
        options=options,
        matched=not found or not any(found[0] is c for c in state.unmatched),  # see _passes
    )


def _set_demo_contacts(state: SearchState, demo_contacts: Sequence[Contact] | None) -> None:
    """With ``match_contact``, what the demos' objects touched (one per demo)."""
    if state.options.match_contact and demo_contacts is not None:
        if len(demo_contacts) != len(state.demos):
            raise InputError(f"{len(demo_contacts)} demo contacts for {len(state.demos)} demos")
        state.demo_contacts = DemoContacts.of(demo_contacts)


def _passes(state: SearchState) -> list[Candidate]:
    """The grid pass, then the upright, rest and refine passes the options ask for."""
    options = state.options
    pool = max(SETTLED_POOL * options.top, 20) if options.require_support else options.top
    found = _grid_pass(state, pool)
    if options.upright_yaws and not state.cancelled():
        found = _upright_pass(state, found, pool)
    if options.rest_poses and not state.cancelled():
        found = _rest_pass(state, found, pool)
    if options.refine and found and not state.cancelled():
        found = _refine_pass(state, found, pool)
    if not found and state.unmatched:
        found = merge([], state.unmatched)  # nothing touches as a demo did: the best others
    return found


def _prepare(
    demo_descriptors: np.ndarray,
    metric,
    reference_model: ObjectModel,
    object_model: ObjectModel,
    options: SearchOptions,
    demo_tilts: Sequence[float] | None,
    demo_contacts: Sequence[Contact] | None = None,
) -> SearchState:
    """Check the inputs and the search's cost; the state the passes share."""
    preset = get_preset(options.preset)
    demos = check_inputs(demo_descriptors, metric, preset)
    if options.match_tilt and demo_tilts is not None:
        demo_tilts = check_tilts(demo_tilts)
        if len(demo_tilts) != len(demos):
            raise InputError(f"{len(demo_tilts)} demo tilts for {len(demos)} demos")
    options.estimate(reference_model, object_model, demo_tilts, demo_contacts).check()
    grid = options.search_grid(reference_model, object_model, demo_contacts)
    rotations, upright_tilts, tilts = options.rotation_sets(demo_tilts)
    tolerance = (
        grid.step * 1.01 if options.support_tolerance is None else float(options.support_tolerance)
    )
    workers = options.workers
    if workers is None:
        workers = 1 if kernel_is_parallel() else max(1, os.cpu_count() or 1)
    state = SearchState(
        options=options,
        preset=preset,
        demos=demos,
        metric=metric,
        reference_model=reference_model,
        object_model=object_model,
        reference_points=reference_model.downsampled(options.leaf),
        object_points=object_model.downsampled(options.leaf),
        grid=grid,
        rotations=rotations,
        upright_tilts=upright_tilts,
        demo_tilts=tilts,
        support_tolerance=tolerance,
        workers=workers,
    )
    state.total = _grid_total(state) + (REFINE_POSES if options.refine else 0)
    return state


def _upright_total(state: SearchState) -> int:
    if not state.options.upright_yaws:
        return 0
    return state.options.upright_yaws * len(state.upright_tilts) * state.grid.halved().count


def _rest_total(state: SearchState) -> int:
    if not state.options.rest_poses:
        return 0
    return rest_pose_count(_rest_grid(state), state.upright_tilts)


def _rest_grid(state: SearchState):
    return rest_grid(state.grid, state.reference_model, state.object_model)


def _grid_total(state: SearchState) -> int:
    """Poses of the grid, the upright and the rest pass (the refinement's come after)."""
    return len(state.rotations) * state.grid.count + _upright_total(state) + _rest_total(state)


# --------------------------------------------------------------------------- passes


def _grid_pass(state: SearchState, pool: int) -> list[Candidate]:
    """The paper's search: the grid × the rotations, the best feasible poses by loss."""
    state.tell("grid", 0, state.total)
    began = time.perf_counter()
    ev = evaluate(state, state.rotations, state.grid.translations())
    state.timings["descriptors"] = ev.seconds_descriptors
    state.timings["grid"] = time.perf_counter() - began
    began = time.perf_counter()
    # Refinement starts from the best few poses: find at least that many.
    want = max(pool, REFINE_SEEDS) if state.options.refine and not ev.cancelled else pool
    found = _best_feasible(state, state.rotations, ev, want, _first_checks(state))
    state.timings["feasibility"] = time.perf_counter() - began
    return found


# With rest poses the grid's and the upright pass's walks check at most this share of
# ``max_checks``: the rest pass tries the poses those settle into, already at rest.
FIRST_CHECKS_SHARE = 0.2


def _first_checks(state: SearchState) -> int | None:
    if not state.options.rest_poses:
        return None
    return max(1, int(state.options.max_checks * FIRST_CHECKS_SHARE))


def _upright_pass(state: SearchState, found: list[Candidate], pool: int) -> list[Candidate]:
    """Standing and lying rotations (or the demos' tilts) at several yaws, half the step."""
    done_before = _grid_total(state) - _upright_total(state) - _rest_total(state)
    state.tell("upright", done_before, state.total)
    began = time.perf_counter()
    options = state.options
    rotations = upright_rotations(options.upright_yaws, state.upright_tilts)
    ev = evaluate(state, rotations, state.grid.halved().translations(), done_before)
    want = max(pool, REFINE_SEEDS) if options.refine else pool
    found = merge(found, _best_feasible(state, rotations, ev, want, _first_checks(state)))
    state.timings["upright"] = time.perf_counter() - began
    return found


def _rest_pass(state: SearchState, found: list[Candidate], pool: int) -> list[Candidate]:
    """The object at rest on what is under it at every x, y of the half-step grid, and the
    best tilted of those slid until they lean on the reference (`teachbot.imitation.rest`)."""
    done_before = _grid_total(state) - _rest_total(state)
    state.tell("rest", done_before, state.total)
    began = time.perf_counter()
    rotations = rest_rotations(state.upright_tilts)
    upright = tilt_degrees(rotations) < UPRIGHT_BELOW
    heights = height_map(state.reference_model)
    parts = []
    # Standing ones on the half-step grid (centred on a top, in a cup), tilted ones on the
    # grid (leaning then slides them to their contact).
    around = _rest_grid(state)
    for chosen, grid in ((upright, around.halved()), (~upright, around)):
        if not chosen.any() or state.cancelled():
            continue
        rots = rotations[chosen]
        xy = np.stack(np.meshgrid(grid.axis(grid.x), grid.axis(grid.y), indexing="ij"), -1)
        xy = xy.reshape(-1, 2)
        z = rest_heights(heights, state.object_model, rots, xy, state.cancelled)
        if z is None:
            break
        moved = np.concatenate([np.broadcast_to(xy, (len(rots), len(xy), 2)), z[..., None]], -1)
        parts.append((rots, evaluate(state, rots, moved, done_before)))
        done_before += len(rots) * len(xy)
    if not parts:
        return found
    rotations, ev = _joined_evaluations(parts)
    if not ev.cancelled:
        rotations, ev = _with_leaning(state, rotations, ev, done_before)
    want = max(pool, REFINE_SEEDS) if state.options.refine else pool
    found = merge(found, _best_feasible(state, rotations, ev, want, at_rest=True))
    if found and not state.cancelled():
        found = merge(found, _rest_nearby(state, found[:NEARBY_SEEDS], heights, pool))
    state.timings["rest"] = time.perf_counter() - began
    return found


def _rest_nearby(state: SearchState, seeds: list[Candidate], heights, pool: int) -> list[Candidate]:
    """The feasible poses at rest around ``seeds`` (their rotations, finer x, y)."""
    step = _rest_grid(state).step
    rotations, moved = nearby_rest_poses(heights, state.object_model, [c.pose for c in seeds], step)
    # Counted last of the rest pass's poses (`rest_pose_count`).
    ev = evaluate(state, rotations, moved, _grid_total(state) - NEARBY_SEEDS * NEARBY_OFFSETS**2)
    return _best_feasible(state, rotations, ev, pool, at_rest=True)


def _with_leaning(
    state: SearchState, rotations: np.ndarray, ev: Evaluation, done_before: int
) -> tuple[np.ndarray, Evaluation]:
    """``ev`` and the leaning poses of its best tilted rest poses (`lean_pose`)."""

    def lean(i: int, r: int) -> np.ndarray | None:
        return lean_pose(
            state.reference_model, state.object_model, rotations[r], ev.translations[i]
        )

    chosen = leaning_seeds(ev.loss, ev.rotation_index, rotations, lean, state.cancelled)
    if not chosen:
        return rotations, ev
    lean_rotations = rotations[ev.rotation_index[[i for i, _ in chosen]]]
    leaning = np.stack([moved for _, moved in chosen])[:, None, :]
    lean_ev = evaluate(state, lean_rotations, leaning, done_before)
    return _joined_evaluations([(rotations, ev), (lean_rotations, lean_ev)])


def _joined_evaluations(
    parts: list[tuple[np.ndarray, Evaluation]],
) -> tuple[np.ndarray, Evaluation]:
    """Several (rotations, evaluation) as one: the rotations concatenated, indices shifted."""
    offsets = np.cumsum([0] + [len(rots) for rots, _ in parts[:-1]])
    evaluation = Evaluation(
        rotation_index=np.concatenate(
            [ev.rotation_index + off for (_, ev), off in zip(parts, offsets, strict=True)]
        ),
        translations=np.concatenate([ev.translations for _, ev in parts]),
        loss=np.concatenate([ev.loss for _, ev in parts]),
        cancelled=any(ev.cancelled for _, ev in parts),
        seconds_descriptors=sum(ev.seconds_descriptors for _, ev in parts),
    )
    return np.concatenate([rots for rots, _ in parts]), evaluation


def _refine_pass(state: SearchState, found: list[Candidate], pool: int) -> list[Candidate]:
    """Finer local grids around the best poses found so far."""
    state.tell("refine", _grid_total(state), state.total)
    began = time.perf_counter()
    rotations, ev = refine(state, found[:REFINE_SEEDS], state.grid.step, _grid_total(state))
    found = merge(found, _best_feasible(state, rotations, ev, pool))
    state.timings["refine"] = time.perf_counter() - began
    return found


# --------------------------------------------------------------------------- feasibility


def _best_feasible(
    state: SearchState,
    rotations: np.ndarray,
    ev: Evaluation,
    count: int,
    checks: int | None = None,
    at_rest: bool = False,
) -> list[Candidate]:
    """The best ``count`` feasible poses by loss (settled and rescored with support),
    checking at most ``checks`` poses (default ``options.max_checks``); ``at_rest``: the
    poses rest already (the rest pass), so what they touch is known before settling."""
    # Cheap vectorised pre-filter: poses whose lowest point is below the table.
    lowest = lowest_offsets(state.object_model, rotations)[ev.rotation_index]
    lowest = lowest + ev.translations[:, 2]
    loss = np.where(lowest < -TABLE_TOLERANCE, np.inf, ev.loss)
    if state.demo_tilts is not None:
        matched = tilt_matches(rotations, state.demo_tilts, state.options.tilt_tolerance)
        loss = np.where(matched[ev.rotation_index], loss, np.inf)
    chosen = _select_feasible(state, rotations, ev, loss, count, checks, at_rest)
    if state.options.require_support:
        chosen = _rescore(state, chosen)
    return chosen


def _select_feasible(
    state: SearchState,
    rotations: np.ndarray,
    ev: Evaluation,
    loss: np.ndarray,
    count: int,
    checks: int | None = None,
    at_rest: bool = False,
) -> list[Candidate]:
    """Walk poses in order of ``loss``; keep the first ``count`` feasible ones.

    With ``require_support`` each pose is settled onto its support first (`settle_pose`);
    the kept pose is the settled one (its loss is still the grid pose's: see `_rescore`).
    """
    options = state.options
    reference, obj = state.reference_model, state.object_model
    found: list[Candidate] = []
    checked = 0
    most = int(options.max_checks if checks is None else checks)
    limit = min(most, int(np.isfinite(loss).sum()))
    for i in np.argsort(loss, kind="stable"):
        if not np.isfinite(loss[i]) or checked >= most:
            break
        # Before every pose, within the drop of settling and between settling and the
        # stability test: a cancel is seen within one collision check.
        if state.cancelled():
            break
        state.tell("feasible", checked, limit, len(found), count)
        checked += 1
        pose = Pose.from_rotation_matrix(rotations[ev.rotation_index[i]], ev.translations[i])
        if at_rest and len(state.unmatched) >= options.top and not _touches_as_a_demo(state, pose):
            continue  # settling moves it by millimetres at most: it would not touch as a demo
        if options.require_support:
            pose = settle_pose(
                reference, obj, pose, state.support_tolerance, cancelled=state.cancelled
            )
            if state.cancelled():
                break
            if pose is None or any(same_pose(pose, c.pose) for c in found):
                continue
            # What it touches before whether it stands: the cheaper test first.
            touches = _touches_as_a_demo(state, pose)
            if not (touches or len(state.unmatched) < options.top):
                continue
            if options.require_stable and not is_stable(reference, obj, pose):
                continue
        elif not is_free(reference, obj, pose):
            continue
        else:
            touches = _touches_as_a_demo(state, pose)
        if not touches:
            if len(state.unmatched) < options.top:
                state.unmatched.append(Candidate(pose, float(loss[i]), True))
            continue
        found.append(Candidate(pose, float(loss[i]), True))
        if len(found) >= count:
            break
    state.checked += checked
    return found


def _touches_as_a_demo(state: SearchState, pose: Pose) -> bool:
    """Whether the pose touches what some demo's object touched (always, unmatched)."""
    if state.demo_contacts is None:
        return True
    return state.demo_contacts.matches(
        pose_contact(state.reference_model, state.object_model, pose)
    )


def _rescore(state: SearchState, candidates: list[Candidate]) -> list[Candidate]:
    """The candidates with their losses recomputed at their (settled) poses, best first."""
    if not candidates:
        return candidates
    rots = np.stack([c.pose.rotation_matrix for c in candidates])
    trans = np.stack([c.pose.translation for c in candidates])
    descriptors = describe_poses(
        state.reference_points, state.object_points, rots, trans, state.preset
    )
    rescored = [
        Candidate(c.pose, float(v), c.collision_free)
        for c, v in zip(candidates, losses(state.metric, descriptors, state.demos), strict=True)
    ]
    return sorted(rescored, key=lambda c: c.loss)
