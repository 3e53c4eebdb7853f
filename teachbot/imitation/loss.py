"""The loss of poses (paper eq. 2): descriptors of posed objects against the demos'.

`evaluate` describes every (rotation, translation) pair of a search rotation by rotation,
in slabs of translations (the descriptor kernel shares the per-rotation products across
the translations of one call); between slabs it reports progress and honours a cancel
event.
"""

from __future__ import annotations

import importlib.util
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET, Preset, describe_poses, get_preset
from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF, ObjectModel, Pose
from teachbot.imitation.state import SearchState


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


def kernel_is_parallel() -> bool:
    """True when `describe_poses` runs the compiled kernel (it parallelises over poses itself)."""
    return importlib.util.find_spec("teachbot._descriptor_kernel") is not None


def losses(metric, descriptors: np.ndarray, demos: np.ndarray) -> np.ndarray:
    """Paper eq. 2: the smallest metric distance to any demonstration."""
    return np.asarray(metric.pairwise(descriptors, demos), dtype=float).min(axis=1)


@dataclass
class Evaluation:
    """Losses of a set of poses, rotation-major: pose i is ``rotations[rotation_index[i]]``
    at ``translations[i]``."""

    rotation_index: np.ndarray  # (P,) into the rotation set
    translations: np.ndarray  # (P, 3)
    loss: np.ndarray  # (P,), inf where not evaluated
    cancelled: bool = False
    seconds_descriptors: float = 0.0


def evaluate(
    state: SearchState, rotations: np.ndarray, translations: np.ndarray, done_before: int = 0
) -> Evaluation:
    """Losses of every (rotation, translation) pair, rotation-major, in chunks.

    Adds the poses described to ``state.evaluated``; ``progress`` counts from
    ``done_before``.  ``translations`` (T, 3) are the same for every rotation, or (R, T, 3)
    one set per rotation (the rest pass's, whose heights depend on the rotation).
    """
    translations = np.asarray(translations, dtype=float)
    per_rotation = translations.ndim == 3
    n_rot, n_trans = len(rotations), translations.shape[-2]
    chunk, cancel, progress = state.options.chunk, state.cancel, state.progress
    jobs = [(r, s, min(s + chunk, n_trans)) for r in range(n_rot) for s in range(0, n_trans, chunk)]
    loss = np.full(n_rot * n_trans, np.inf)
    lock = threading.Lock()
    counts = {"done": done_before, "evaluated": 0, "seconds": 0.0}

    def run(job: tuple[int, int, int]) -> None:
        r, start, stop = job
        if cancel is not None and cancel.is_set():
            return
        count = stop - start
        began = time.perf_counter()
        rot = np.broadcast_to(rotations[r], (count, 3, 3))
        moved = translations[r, start:stop] if per_rotation else translations[start:stop]
        desc = describe_poses(state.reference_points, state.object_points, rot, moved, state.preset)
        seconds = time.perf_counter() - began
        loss[r * n_trans + start : r * n_trans + stop] = losses(state.metric, desc, state.demos)
        with lock:
            counts["done"] += count
            counts["evaluated"] += count
            counts["seconds"] += seconds
            done = counts["done"]
        if progress is not None:
            progress(done, state.total)

    if state.workers <= 1 or len(jobs) == 1:
        for job in jobs:
            run(job)
    else:
        with ThreadPoolExecutor(max_workers=state.workers) as pool:
            list(pool.map(run, jobs))
    state.evaluated += counts["evaluated"]
    return Evaluation(
        rotation_index=np.repeat(np.arange(n_rot), n_trans),
        translations=(
            translations.reshape(-1, 3) if per_rotation else np.tile(translations, (n_rot, 1))
        ),
        loss=loss,
        cancelled=state.cancelled(),
        seconds_descriptors=counts["seconds"],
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
    return losses(metric, descriptors, demos)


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
