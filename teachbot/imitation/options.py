"""How the pose search searches: one frozen options object, its presets, its bounds.

`SearchOptions.paper()` is the paper's search (§6.2, the released code's grid and
rotations): the library's default and `teachbot imitate`'s, which its flags build on.
`SearchOptions.placement()` is how `teachbot teach` places objects unless
``--paper-search``: tilted as the demos held their objects, settled onto their support and
not tipping over (`teachbot imitate --match-tilt --require-stable` searches the same way).

Every number is checked against a range when the options are made, and `estimate` says how
many poses a search describes and how much memory it holds before any of it starts, so that
a mistyped ``--step 1e-4`` is refused in a line instead of allocating hundreds of GiB.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Integral, Real
from typing import TYPE_CHECKING

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET, PRESETS, Preset, get_preset
from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF, ObjectModel
from teachbot.imitation.grid import Grid, grid_for
from teachbot.imitation.rest import (
    LEAN_SEEDS,
    NEARBY_OFFSETS,
    NEARBY_SEEDS,
    rest_grid,
    rest_rotation_counts,
)
from teachbot.imitation.rotations import (
    TILT_TOLERANCE,
    UPRIGHT_TILTS,
    check_tilts,
    search_rotations,
    tilted_rotation_sets,
)

if TYPE_CHECKING:
    from teachbot.imitation.contact import Contact

# Translations per descriptor call: small enough for prompt progress and cancel, large
# enough that the kernel's per-rotation work is shared by many poses.
DEFAULT_CHUNK = 1024
# Feasibility checks per search at most (each costs a collision query, more with support).
DEFAULT_MAX_CHECKS = 5000

# Local refinement: around each of the best grid poses, a local grid of half the step
# (5 × 5 × 5 offsets spanning ± one step) × the pose's rotation and a few small tilts of
# it, in two rounds, the second around the first's winners at half the spacing again.
REFINE_SEEDS = 5
REFINE_OFFSETS = 5
REFINE_TILTS = 4
REFINE_TILT_DEGREES = 10.0
REFINE_ROUNDS = 2
REFINE_POSES = REFINE_ROUNDS * REFINE_SEEDS * (1 + REFINE_TILTS) * REFINE_OFFSETS**3

# Bounds of the numeric options (inclusive).
LIMITS: dict[str, tuple[float, float]] = {
    "leaf": (0.002, 1.0),  # m; below 2 mm the clouds hold every dense surface sample
    "rotations": (1, 10_000),
    "seed": (0, 2**32 - 1),  # numpy's seed range
    "top": (1, 1_000),
    "upright_yaws": (0, 360),
    "support_tolerance": (0.0, 1.0),  # m
    "tilt_tolerance": (0.0, 180.0),  # degrees
    "workers": (1, 256),
    "chunk": (1, 65_536),
    "max_checks": (1, 1_000_000),
}
MAX_GRID_COORDINATE = 100.0  # m from the reference, either way
# What one search may cost, checked by `SearchEstimate.check` before it starts.  At the
# descriptor kernel's ~10,000–50,000 poses/s on two cores, 20 million poses are 7–30 min.
MAX_POSES = 20_000_000
MAX_SEARCH_BYTES = 4 * 1024**3
# Memory the search holds per described pose: its loss, rotation index and translation
# (8 + 8 + 24 bytes) and the feasibility walk's masked copies and argsort (about 56 more);
# per translation of a grid, the (T, 3) array and meshgrid's temporaries.
BYTES_PER_POSE = 96
BYTES_PER_TRANSLATION = 48


class SearchOptionError(InputError):
    """A search option out of its range; ``option`` names the field (the CLI names the flag)."""

    def __init__(self, option: str, problem: str) -> None:
        super().__init__(f"{option} {problem}")
        self.option = option
        self.problem = problem


@dataclass(frozen=True)
class SearchEstimate:
    """What a search would cost: the poses it describes and the memory it holds (bytes)."""

    poses: int
    bytes: int
    translations: int

    def check(self) -> None:
        """Refuse a search over `MAX_POSES` poses or `MAX_SEARCH_BYTES` of memory.

        Raises
        ------
        InputError
            Naming the estimate and the limit.
        """
        if self.poses > MAX_POSES or self.bytes > MAX_SEARCH_BYTES:
            raise InputError(
                f"the search would describe {self.poses:,} poses ({self.translations:,}"
                f" translations) holding about {_gib(self.bytes)} of memory; the limit is"
                f" {MAX_POSES:,} poses and {_gib(MAX_SEARCH_BYTES)}: use a larger grid step,"
                " fewer rotations or upright yaws, or a smaller grid"
            )


def rest_pose_count(grid: Grid, tilts: Sequence[float]) -> int:
    """Poses the rest pass describes at most on its grid (`rest_grid`): its upright
    rotations × the x, y of the half-step grid, its tilted ones × the grid's, the leaning
    poses and those tried nearby the best at rest."""
    upright, tilted = rest_rotation_counts(tilts)
    hx, hy, _ = grid.halved().shape
    x, y, _ = grid.shape
    return upright * hx * hy + tilted * x * y + LEAN_SEEDS + NEARBY_SEEDS * NEARBY_OFFSETS**2


def _gib(count: int) -> str:
    return f"{count / 1024**3:.1f} GiB"


@dataclass(frozen=True)
class SearchOptions:
    """How `search_pose` searches (paper §6.2 and what goes past it).

    Attributes
    ----------
    preset : str or Preset
        Descriptor preset the demos were described with.
    leaf : float
        Voxel leaf (m) of the clouds the descriptor sees.
    grid : Grid or None
        The translations; None: the default grid (x, y ∈ [−0.20, 0.20], z ∈ [0, 0.20],
        step 0.02 m), grown when the objects are larger (`grid_for`).
    rotations : int
        Rotations per translation: identity, 90° about x, then uniform random (seeded).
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
        each at this many yaws over a half turn) on a grid of half the step; its feasible
        poses join the first pass's by loss.
    require_support : bool
        Settle poses onto their support; reject floating ones and those whose foot would
        not rest where the drop stops them (`settle_pose`).
    support_tolerance : float or None
        Largest gap (m) that still counts as resting; None: the grid step.
    require_stable : bool
        Also reject settled poses whose centre of mass is not over their support points
        (leaning on the reference counts as supported); implies ``require_support``.
    match_tilt : bool
        Keep only poses tilted as some demo tilted its object, within ``tilt_tolerance``
        (the search then needs the demos' tilts, ``demo_tilts``).
    tilt_tolerance : float
        Degrees (see ``match_tilt``).
    rest_poses : bool
        Also try the object resting on what is under it (`teachbot.imitation.rest`): the
        upright pass's tilts at several yaws (tilted ones towards several directions) at
        every x, y of a grid of half the step, lowered onto a height map of the
        reference or the table; the best tilted ones are also slid, foot on their
        support, until they lean on the reference.
    match_contact : bool
        Keep only poses that touch what the demos' objects touched (the reference, the
        table, both; `teachbot.imitation.contact`), as far and as high, covering an
        opening and hanging over the reference's edge as they did
        (`teachbot.imitation.outline`), when the search is given each demo's contact
        (``demo_contacts``); without them nothing is matched.  When no pose
        touches as a demo did, the best of the others are returned.  The default grid
        then also reaches as far from the reference as the demos' objects stood
        (`search_grid`).
    workers : int or None
        Threads over chunks of translations; None: 1 when the descriptor kernel
        parallelises itself (numba), else the number of cores.
    chunk : int
        Translations per descriptor call.
    max_checks : int
        At most this many poses are checked for feasibility (in order of loss).
    """

    preset: str | Preset = DEFAULT_PRESET
    leaf: float = DEFAULT_LEAF
    grid: Grid | None = None
    rotations: int = 10
    seed: int = 0
    top: int = 5
    refine: bool = False
    upright_yaws: int = 0
    require_support: bool = False
    support_tolerance: float | None = None
    require_stable: bool = False
    match_tilt: bool = False
    tilt_tolerance: float = TILT_TOLERANCE
    rest_poses: bool = False
    match_contact: bool = False
    workers: int | None = None
    chunk: int = DEFAULT_CHUNK
    max_checks: int = DEFAULT_MAX_CHECKS

    def __post_init__(self) -> None:
        try:
            get_preset(self.preset)
        except ValueError as exc:
            raise SearchOptionError("preset", str(exc)) from None
        for name in ("rotations", "seed", "top", "upright_yaws", "chunk", "max_checks"):
            _check_int(name, getattr(self, name))
        if self.workers is not None:
            _check_int("workers", self.workers)
        for name in ("leaf", "tilt_tolerance"):
            _check_real(name, getattr(self, name))
        if self.support_tolerance is not None:
            _check_real("support_tolerance", self.support_tolerance)
        if self.grid is not None:
            _check_grid(self.grid)
        if self.require_stable and not self.require_support:
            object.__setattr__(self, "require_support", True)  # stability is of a settled pose

    # ------------------------------------------------------------------ presets

    @classmethod
    def paper(cls, **changes) -> SearchOptions:
        """The paper's search: the grid × 10 rotations, collision-free poses by loss."""
        return cls(**changes)

    @classmethod
    def placement(cls, **changes) -> SearchOptions:
        """How `teachbot teach` and `teachbot imitate` place by default: tilted as the
        demos' objects, also at rest on their support and leaning on the reference,
        touching what the demos' objects touched, settled and stable."""
        fixed = {
            "match_tilt": True,
            "require_support": True,
            "require_stable": True,
            "rest_poses": True,
            "match_contact": True,
        }
        return cls(**{**fixed, **changes})

    def replace(self, **changes) -> SearchOptions:
        """A copy with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ cost

    def search_grid(
        self,
        reference_model: ObjectModel,
        object_model: ObjectModel,
        demo_contacts: Sequence[Contact] | None = None,
    ) -> Grid:
        """The grid the search runs over for these two objects: ``grid`` (or `grid_for`'s,
        reaching as far from the reference as the demos' objects stood with
        ``match_contact``) with a level just above the reference's top
        (`Grid.with_top_level`)."""
        if self.grid is not None:
            grid = self.grid
        else:
            grid = grid_for(reference_model, object_model, gap=self.demo_gap(demo_contacts))
        return grid.with_top_level(reference_model, object_model)

    def demo_gap(self, demo_contacts: Sequence[Contact] | None) -> float:
        """How far (m) from their reference the demos' objects stood, the farthest: with
        ``match_contact`` and the demos' contacts, else 0 (the paper's grid)."""
        if not self.match_contact or not demo_contacts:
            return 0.0
        gaps = [c.gap for c in demo_contacts if math.isfinite(c.gap)]
        return max(gaps, default=0.0)

    def rotation_sets(
        self, demo_tilts: Sequence[float] | None = None
    ) -> tuple[np.ndarray, list[float], np.ndarray | None]:
        """The first pass's rotations, the upright pass's tilts and the checked demo tilts.

        With ``match_tilt`` only rotations tilted like a demo's object, plus one per group
        of demo tilts none covers (`tilted_rotation_sets`); ``demo_tilts`` are then needed.
        """
        rotations = search_rotations(self.rotations, self.seed)
        if not self.match_tilt:
            return rotations, list(UPRIGHT_TILTS), None
        if demo_tilts is None:
            raise InputError("matching the demos' tilts needs each demo's tilt (demo_tilts)")
        tilts = check_tilts(demo_tilts)
        rotations, upright_tilts = tilted_rotation_sets(rotations, tilts, self.tilt_tolerance)
        return rotations, upright_tilts, tilts

    def estimate(
        self,
        reference_model: ObjectModel,
        object_model: ObjectModel,
        demo_tilts: Sequence[float] | None = None,
        demo_contacts: Sequence[Contact] | None = None,
    ) -> SearchEstimate:
        """What a search of ``object_model`` next to ``reference_model`` would cost: the
        poses `search_pose` describes with these options (and ``demo_tilts`` with
        ``match_tilt``, ``demo_contacts`` with ``match_contact``), the refinement's at most."""
        grid = self.search_grid(reference_model, object_model, demo_contacts)
        rotations, upright_tilts, _ = self.rotation_sets(demo_tilts)
        translations = grid.count
        poses = len(rotations) * translations
        if self.upright_yaws:
            upright = grid.halved().count
            translations += upright
            poses += self.upright_yaws * len(upright_tilts) * upright
        if self.refine:
            poses += REFINE_POSES
        if self.rest_poses:
            rest = rest_grid(grid, reference_model, object_model)
            poses += rest_pose_count(rest, upright_tilts)
            translations += rest.halved().count
        return SearchEstimate(
            poses=poses,
            bytes=poses * BYTES_PER_POSE + translations * BYTES_PER_TRANSLATION,
            translations=translations,
        )

    # ------------------------------------------------------------------ saving

    def to_json(self) -> dict:
        """The options as JSON values (saved with each imitation result)."""
        data = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}
        data["preset"] = get_preset(self.preset).name
        data["grid"] = None if self.grid is None else self.grid.to_json()
        return data

    @classmethod
    def from_json(cls, data: dict) -> SearchOptions:
        """Options from `to_json`; unknown keys are refused."""
        if not isinstance(data, dict):
            raise InputError("search options must be a JSON object")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError(f"unknown search options: {', '.join(unknown)}")
        values = dict(data)
        if values.get("grid") is not None:
            values["grid"] = Grid.from_json(values["grid"])
        preset = values.get("preset", DEFAULT_PRESET)
        if not isinstance(preset, str) or preset not in PRESETS:
            raise InputError(f"unknown descriptor preset {preset!r}")
        return cls(**values)

    def changes(self) -> list[str]:
        """What differs from the paper's search, one item per option (``top=2``)."""
        base = SearchOptions()
        return [
            _show(f.name, getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in ("workers", "chunk") and getattr(self, f.name) != getattr(base, f.name)
        ]

    def summary(self) -> str:
        """One line for people: what differs from the paper's search."""
        changed = self.changes()
        return "the paper's search" + (f" with {', '.join(changed)}" if changed else "")


def _stored(data: dict | None) -> SearchOptions | str:
    """A placement's stored options, or why there are none to read."""
    if data is None:
        return "search options not recorded"
    try:
        return SearchOptions.from_json(data)
    except (InputError, TypeError, ValueError):
        return "search options not readable"


def options_summary(data: dict | None) -> str:
    """One line on how a stored placement was searched (its `SearchOptions.to_json`).

    Never raises: results stored before the options were saved, or options this version
    cannot read, are said to be so.
    """
    options = _stored(data)
    return options if isinstance(options, str) else options.summary()


def options_items(data: dict | None) -> list[str]:
    """`options_summary` as items: the options that differ from the paper's search
    (``["grid x …", "top=2"]``), else one item saying it was the paper's search, or that the
    options were not recorded or cannot be read.  Never raises."""
    options = _stored(data)
    if isinstance(options, str):
        return [options]
    return options.changes() or ["the paper's search"]


def _plain(value):
    """A JSON value of an option (numpy numbers as Python's)."""
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        return float(value)
    return value


def _show(name: str, value) -> str:
    if isinstance(value, Grid):
        x, y, z = (f"{lo:g}..{hi:g}" for lo, hi in (value.x, value.y, value.z))
        return f"grid x {x} y {y} z {z} step {value.step:g}"
    if isinstance(value, Preset):
        value = value.name
    return f"{name}={value:g}" if isinstance(value, float) else f"{name}={value}"


def _check_int(name: str, value) -> None:
    lo, hi = LIMITS[name]
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise SearchOptionError(name, f"must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise SearchOptionError(name, f"must be within [{lo:,}, {hi:,}], got {value:,}")


def _check_real(name: str, value) -> None:
    lo, hi = LIMITS[name]
    if isinstance(value, bool) or not isinstance(value, Real):
        raise SearchOptionError(name, f"must be a number, got {value!r}")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise SearchOptionError(name, f"must be within [{lo:g}, {hi:g}], got {value!r}")


def _check_grid(grid: Grid) -> None:
    if not isinstance(grid, Grid):
        raise SearchOptionError("grid", f"must be a Grid, got {type(grid).__name__}")
    if max(abs(v) for v in (*grid.x, *grid.y, *grid.z)) > MAX_GRID_COORDINATE:
        raise SearchOptionError(
            "grid", f"bounds must lie within ±{MAX_GRID_COORDINATE:g} m of the reference"
        )
    if grid.count == 0:
        raise SearchOptionError("grid", "holds no translations")
