"""The searched rotations, and matching them to the tilts the demos held their objects at."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from teachbot.errors import InputError
from teachbot.geometry import tilt_degrees

# With demo tilts (`search_pose`): a pose's tilt from upright must be this close (degrees)
# to some demo's.  The synthetic set's objects stand at 0–6°, lean at 13–72° and lie at
# 84–95°: within 10° a lying lid (90°) stays apart from demos of leaning ones.
TILT_TOLERANCE = 10.0
# The upright pass's tilts when the demos' tilts are not matched: standing and lying.
UPRIGHT_TILTS = (0.0, 90.0)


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


def upright_rotations(yaws: int, tilts: Sequence[float] = UPRIGHT_TILTS) -> np.ndarray:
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


def tilted_rotation_sets(
    rotations: np.ndarray, demo_tilts: np.ndarray, tolerance: float
) -> tuple[np.ndarray, list[float]]:
    """The grid's rotations and the upright pass's tilts when the demos' tilts are matched.

    Rotations at other tilts than the demos' would be dropped anyway, so they are not even
    described; the grid gains one rotation per uncovered group of demo tilts, and the
    upright pass keeps standing / lying where a demo does and adds each group's tilt.
    """
    kept = rotations[tilt_matches(rotations, demo_tilts, tolerance)]
    extra = tilt_representatives(demo_tilts, list(tilt_degrees(kept)), tolerance)
    if extra:
        kept = np.concatenate([kept, upright_rotations(1, extra)])
    standard = [t for t in UPRIGHT_TILTS if np.min(np.abs(demo_tilts - t)) <= tolerance]
    return kept, standard + tilt_representatives(demo_tilts, standard, tolerance)
