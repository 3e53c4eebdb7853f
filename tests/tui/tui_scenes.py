"""A small, deterministic set of scenes for the teaching-app tests.

Three base relations (the database D) and two held-out ones (the demo sets), built from the
household library with a little seeded jitter, so that a whole session runs in seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teachbot.geometry import (
    Pose,
    box_mesh,
    cylinder_mesh,
    load_model,
    open_cup_mesh,
    register_builtin,
)
from teachbot.imitation import Grid, SearchOptions
from teachbot.scene import Placement, Scene
from teachbot.store import Store
from teachbot.tui.records import DemoSet

# Test objects built from the core shape builders, so that the tests (and their snapshots)
# do not move when the household library is retuned.
_SHAPES = {
    "tui_small_box": lambda: box_mesh((0.14, 0.08, 0.065)),
    "tui_book": lambda: box_mesh((0.24, 0.17, 0.03)),
    "tui_big_box": lambda: box_mesh((0.32, 0.19, 0.115)),
    "tui_board": lambda: box_mesh((0.30, 0.20, 0.015)),
    "tui_cup": lambda: open_cup_mesh(0.04, 0.09),
    "tui_can": lambda: cylinder_mesh(0.033, 0.122, sections=24),
    "tui_mug": lambda: open_cup_mesh(0.05, 0.095),
    "tui_flat_can": lambda: cylinder_mesh(0.043, 0.04, sections=24),
    "tui_shaker": lambda: cylinder_mesh(0.021, 0.09, sections=16),
}
for _name, _factory in _SHAPES.items():
    register_builtin(_name, _factory)

REFERENCES = ("tui_small_box", "tui_book", "tui_big_box", "tui_board")
OBJECTS = ("tui_cup", "tui_can", "tui_mug", "tui_flat_can", "tui_shaker")
BASE_RELATIONS = ("on top", "next to", "behind")
HELD_OUT = ("high above", "diagonal")


def _offset(relation: str, reference: str, obj: str, rng: np.random.Generator) -> np.ndarray:
    ref_bounds = load_model(f"builtin:{reference}").bounds
    obj_bounds = load_model(f"builtin:{obj}").bounds
    ref_half = ref_bounds[1, :2]
    obj_half = obj_bounds[1, :2]
    top = ref_bounds[1, 2]
    jitter = rng.uniform(-0.015, 0.015, size=3)
    if relation == "on top":
        return np.array([jitter[0], jitter[1], top + 0.001])
    if relation == "next to":
        return np.array([ref_half[0] + obj_half[0] + 0.03 + jitter[0], jitter[1], 0.0])
    if relation == "behind":
        return np.array([jitter[0], ref_half[1] + obj_half[1] + 0.03 + jitter[1], 0.0])
    if relation == "high above":
        return np.array([jitter[0], jitter[1], top + 0.12 + jitter[2]])
    if relation == "diagonal":
        gap = ref_half + obj_half + 0.04 + jitter[:2]
        return np.array([gap[0], gap[1], 0.0])
    raise ValueError(relation)


def make_scenes(relations: tuple[str, ...], per_relation: int, seed: int = 0) -> list[Scene]:
    """``per_relation`` scenes of each relation, objects cycling through the library."""
    rng = np.random.default_rng(seed)
    scenes = []
    for r, relation in enumerate(relations):
        for i in range(per_relation):
            reference = REFERENCES[(i + r) % len(REFERENCES)]
            obj = OBJECTS[(2 * i + r) % len(OBJECTS)]
            offset = _offset(relation, reference, obj, rng)
            scenes.append(
                Scene(
                    name=f"{relation.replace(' ', '_')}_{i:02d}",
                    reference=Placement(f"builtin:{reference}", Pose.identity()),
                    object=Placement(f"builtin:{obj}", Pose(offset, np.array([1.0, 0, 0, 0]))),
                    relation=relation,
                    source="tests",
                )
            )
    return scenes


def demo_sets() -> list[DemoSet]:
    """Three demos of each held-out relation."""
    sets = []
    for relation in HELD_OUT:
        scenes = [s for s in make_scenes(HELD_OUT, 3, seed=1) if s.relation == relation]
        sets.append(DemoSet(f"{relation}  ({len(scenes)} demos, built-in)", relation, scenes))
    return sets


# A tiny pose search: 5 × 5 × 3 translations × 2 rotations = 150 poses.
SEARCH_OPTIONS = SearchOptions(
    grid=Grid(x=(-0.10, 0.10), y=(-0.10, 0.10), z=(0.0, 0.10), step=0.05),
    rotations=2,
    top=2,
    workers=1,
)
NEIGHBOURS = 3  # Q per demo: three demos ask at most nine queries


def build_small_database(path: Path) -> None:
    """30 scenes of the three base relations, their descriptors and a χ² prior."""
    from teachbot.metrics import baseline
    from teachbot.store.building import populate

    scenes = make_scenes(BASE_RELATIONS, per_relation=10)
    X = np.array([scene.descriptor() for scene in scenes])
    prior = baseline("chi2").fit(X)
    with Store.create_empty(path) as store:
        populate(store, scenes, X, prior)
