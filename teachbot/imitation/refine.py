"""Local refinement around the best grid poses: finer local grids and small tilts."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from teachbot.imitation.loss import Evaluation, evaluate
from teachbot.imitation.options import (
    REFINE_OFFSETS,
    REFINE_ROUNDS,
    REFINE_TILT_DEGREES,
    REFINE_TILTS,
)
from teachbot.imitation.result import Candidate
from teachbot.imitation.state import SearchState


def _offsets(spacing: float) -> np.ndarray:
    """(REFINE_OFFSETS³, 3) offsets spanning ± (REFINE_OFFSETS // 2) · ``spacing``."""
    offsets_1d = spacing * (np.arange(REFINE_OFFSETS) - REFINE_OFFSETS // 2)
    return np.stack(np.meshgrid(offsets_1d, offsets_1d, offsets_1d, indexing="ij"), -1).reshape(
        -1, 3
    )


def refine(
    state: SearchState, seeds: list[Candidate], step: float, done_before: int
) -> tuple[np.ndarray, Evaluation]:
    """Evaluate local grids around ``seeds`` in `REFINE_ROUNDS` rounds.

    Each round: around each seed, its rotation and `REFINE_TILTS` random small tilts of it
    × offsets of half the previous spacing (the first: half of ``step``); the next round
    starts from each local grid's best pose.

    Returns
    -------
    rotations : (P, 3, 3) array
        One rotation per evaluated pose.
    Evaluation
        The poses' translations and losses (``rotation_index`` into ``rotations``).
    """
    rng = np.random.default_rng([state.options.seed, 1])
    spacing = step / 2
    batches = []
    done = done_before
    current = [(c.pose.rotation_matrix, c.pose.translation) for c in seeds]
    for _ in range(REFINE_ROUNDS):
        offsets = _offsets(spacing)
        next_round = []
        for rotation, translation in current:
            tilts = Rotation.from_rotvec(
                rng.normal(size=(REFINE_TILTS, 3)) * np.deg2rad(REFINE_TILT_DEGREES) / math.sqrt(3)
            ).as_matrix()
            rots = np.concatenate([rotation[None], tilts @ rotation], axis=0)
            ev = evaluate(state, rots, translation + offsets, done_before=done)
            done += len(rots) * len(offsets)
            batches.append((rots[ev.rotation_index], ev.translations, ev.loss))
            best = int(np.argmin(ev.loss))
            next_round.append((rots[ev.rotation_index[best]], ev.translations[best]))
            if ev.cancelled:
                return _joined(batches)
        current = next_round
        spacing /= 2
    return _joined(batches)


_Batch = tuple[np.ndarray, np.ndarray, np.ndarray]  # rotations, translations, losses


def _joined(batches: list[_Batch]) -> tuple[np.ndarray, Evaluation]:
    rotations = np.concatenate([b[0] for b in batches])
    evaluation = Evaluation(
        rotation_index=np.arange(len(rotations)),
        translations=np.concatenate([b[1] for b in batches]),
        loss=np.concatenate([b[2] for b in batches]),
    )
    return rotations, evaluation
