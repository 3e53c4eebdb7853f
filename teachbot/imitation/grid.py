"""The searched translations: an axis-aligned grid through the reference's origin."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teachbot.errors import InputError
from teachbot.geometry import ObjectModel

# `grid_for` may grow the default grid's translation count by at most this factor.
MAX_GRID_GROWTH = 3
# `Grid.with_top_level`: the object this far (m) above the reference's top (touching
# counts as a collision).
TOP_CLEARANCE = 0.002
# `grid_for`'s ``gap`` is at most this (m): a demo's object 2 m away asks for no 4 m grid.
MAX_GAP = 0.5


@dataclass(frozen=True)
class Grid:
    """An axis-aligned grid of object translations (m), bounds inclusive, through the origin.

    The released code's default: x, y ∈ [−0.20, 0.20], z ∈ [0, 0.20], step 0.02
    (21 × 21 × 11 = 4,851 translations).  ``levels``: heights (m) the z axis holds besides
    the step's multiples (`with_top_level`: just above the reference's top), those within
    the z range and not already on the axis.
    """

    x: tuple[float, float] = (-0.20, 0.20)
    y: tuple[float, float] = (-0.20, 0.20)
    z: tuple[float, float] = (0.0, 0.20)
    step: float = 0.02
    levels: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        values = [*self.x, *self.y, *self.z, self.step, *self.levels]
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"grid bounds and step must be finite, got {self}")
        if not self.step > 0:
            raise InputError(f"grid step must be positive, got {self.step}")
        for axis, (lo, hi) in zip("xyz", (self.x, self.y, self.z), strict=True):
            if hi < lo:
                raise InputError(f"grid {axis} range is empty: [{lo}, {hi}]")

    def _indices(self, bounds: tuple[float, float]) -> tuple[float, int, int]:
        """(anchor, first, last): the axis holds anchor + step · k for k in [first, last]."""
        lo, hi = bounds
        anchor = 0.0 if lo <= 0.0 <= hi else lo
        first = math.ceil((lo - anchor) / self.step - 1e-6)
        last = math.floor((hi - anchor) / self.step + 1e-6)
        return anchor, first, last

    def axis(self, bounds: tuple[float, float]) -> np.ndarray:
        """The grid's values within ``bounds``: multiples of the step when the range holds
        0, the reference's origin (so the poses straight above its centre are on the grid
        whatever the step), else ``lo`` plus multiples of it."""
        anchor, first, last = self._indices(bounds)
        return anchor + self.step * np.arange(first, last + 1)

    def _extra_levels(self) -> list[float]:
        """``levels`` within the z range and not on the step's multiples (nor repeated)."""
        anchor, first, last = self._indices(self.z)
        extra: list[float] = []
        for level in sorted(self.levels):
            if not self.z[0] - 1e-9 <= level <= self.z[1] + 1e-9:
                continue
            k = round((level - anchor) / self.step)
            on_axis = first <= k <= last and abs(anchor + k * self.step - level) < 1e-6
            if not on_axis and all(abs(level - e) >= 1e-6 for e in extra):
                extra.append(float(level))
        return extra

    def z_axis(self) -> np.ndarray:
        """The z values: the step's (`axis`) and the extra ``levels``, ascending."""
        return np.sort(np.concatenate([self.axis(self.z), self._extra_levels()]))

    @property
    def shape(self) -> tuple[int, int, int]:
        """Values per axis, counted without building the axes (a tiny step stays cheap)."""
        counts = []
        for bounds in (self.x, self.y, self.z):
            _, first, last = self._indices(bounds)
            counts.append(max(0, last - first + 1))
        counts[2] += len(self._extra_levels())
        return tuple(counts)  # type: ignore[return-value]

    @property
    def count(self) -> int:
        """The number of translations (x · y · z values), without building them."""
        return math.prod(self.shape)

    def translations(self) -> np.ndarray:
        """(T, 3) translations, x slowest and z fastest."""
        xs, ys, zs = self.axis(self.x), self.axis(self.y), self.z_axis()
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
            levels=tuple(level * factor for level in self.levels),
        )

    def halved(self) -> Grid:
        """The same bounds and levels at half the step (the upright pass's grid)."""
        return Grid(self.x, self.y, self.z, self.step / 2, self.levels)

    def with_top_level(self, reference_model: ObjectModel, object_model: ObjectModel) -> Grid:
        """The grid with one more level: the object, unrotated, just above the reference's
        top (`TOP_CLEARANCE` above it).  On a grid coarser than the reference's height
        the step's levels may all miss the thin band in which an object stands on it (a
        4 cm grid over a 6.5 cm box: 4 cm inside it, 8 cm 1.5 cm above it)."""
        top = float(reference_model.bounds[1, 2] - object_model.bounds[0, 2]) + TOP_CLEARANCE
        return Grid(self.x, self.y, self.z, self.step, (*self.levels, top))

    def to_json(self) -> dict:
        data = {"x": list(self.x), "y": list(self.y), "z": list(self.z), "step": self.step}
        if self.levels:
            data["levels"] = list(self.levels)
        return data

    @classmethod
    def from_json(cls, data: dict) -> Grid:
        try:
            return cls(
                x=_pair(data["x"]),
                y=_pair(data["y"]),
                z=_pair(data["z"]),
                step=float(data["step"]),
                levels=tuple(float(v) for v in data.get("levels", ())),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"not a search grid: {exc}") from None


def _pair(values) -> tuple[float, float]:
    lo, hi = values
    return float(lo), float(hi)


DEFAULT_GRID = Grid()


def grid_for(
    reference_model: ObjectModel,
    object_model: ObjectModel,
    base: Grid = DEFAULT_GRID,
    gap: float = 0.0,
) -> Grid:
    """The search grid for two objects: ``base``, grown when the objects need more room.

    The object may sit anywhere within its own largest extent of the reference's bounding
    box (beside it, on top of it), and, beside it, ``gap`` (m, the demos' farthest, at most
    `MAX_GAP`) away from it: each bound of ``base`` is pushed out to cover that.  The step
    stays ``base.step`` unless the grown grid holds more than `MAX_GRID_GROWTH` times
    ``base``'s translations; then it grows just enough to stay within that.
    """
    bounds = reference_model.bounds
    extent = float(np.max(object_model.extents))
    # The object's centre is half its extent beyond the gap; horizontally only.
    reach = max(extent, min(max(float(gap), 0.0), MAX_GAP) + extent / 2)
    x = (min(base.x[0], bounds[0, 0] - reach), max(base.x[1], bounds[1, 0] + reach))
    y = (min(base.y[0], bounds[0, 1] - reach), max(base.y[1], bounds[1, 1] + reach))
    z = (base.z[0], max(base.z[1], bounds[1, 2] + extent))
    grown = Grid(x=x, y=y, z=z, step=base.step)
    limit = MAX_GRID_GROWTH * base.count
    count = grown.count
    if count > limit:
        grown = Grid(x=x, y=y, z=z, step=base.step * (count / limit) ** (1 / 3))
    return grown
