"""The interactive experiment (paper §7.F, Table II) with a geometric judge.

The paper let people teach, then showed them, blind and in random order, the placement each
metric produced for the same demos, and averaged their scores (good 1 / half 0.5 / wrong 0)
per metric.  Here the oracle teacher gives the demos and the dataset's relation check judges:
for each of the five held-out relations and each random order, five of the relation's
held-out scenes are the demos, the two new objects are the relation's reserved pair
(`generalize.choose_new_objects`), and each metric — a prior of its kind fitted on the base
scenes, as `teachbot study` uses — places the object with the pose search `teachbot teach`
uses (the demos' tilts, settled, at rest).  The best pose is scored by `judge`.

People judge with their eyes, not with these checks, so the figures answer "does the
metric find the relation" rather than "does it look right"; `teachbot study` collects the
latter.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET
from teachbot.errors import InputError
from teachbot.evaluation.running import dataset_or_default, timed_messages
from teachbot.geometry import DEFAULT_LEAF
from teachbot.study import PAPER_METHODS, PAPER_TABLE_II, score_statistics

DEMOS = 5
ORDERS = 3
#: The search of `teachbot teach` (`teachbot.cli.teach.PLACEMENT_OPTIONS`, without the CLI).


@dataclass(frozen=True)
class InteractiveOptions:
    """What `run_interactive` does.

    Attributes
    ----------
    methods : metric kinds (`teachbot.metrics.METRIC_NAMES`).
    orders : random orders (demo sets) per relation.
    demos : demos per set.
    seed : seeds the orders, the candidates' object choice and the learned metrics.
    grid_step : pose-search grid step (m); ``None``: the default grid.
    relations : held-out relations to run (default: all five).
    """

    methods: tuple[str, ...] = PAPER_METHODS
    orders: int = ORDERS
    demos: int = DEMOS
    seed: int = 0
    grid_step: float | None = None
    preset: str = DEFAULT_PRESET
    leaf: float = DEFAULT_LEAF
    relations: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        from teachbot.datasets import HELD_OUT_RELATIONS
        from teachbot.metrics import METRIC_NAMES

        if self.relations is not None and (
            not self.relations or not set(self.relations) <= set(HELD_OUT_RELATIONS)
        ):
            raise InputError(
                f"relations must be held-out ones ({', '.join(HELD_OUT_RELATIONS)}),"
                f" got {self.relations!r}"
            )

        if not isinstance(self.orders, int) or not 1 <= self.orders <= 100:
            raise InputError(f"--orders must be between 1 and 100, got {self.orders!r}")
        if not isinstance(self.demos, int) or not 1 <= self.demos <= 30:
            raise InputError(f"demos per set must be between 1 and 30, got {self.demos!r}")
        unknown = [m for m in self.methods if m not in METRIC_NAMES]
        if unknown or not self.methods:
            raise InputError(
                f"unknown metric {', '.join(unknown) or '(none)'}"
                f" (known: {', '.join(METRIC_NAMES)})"
            )
        if self.grid_step is not None and not 0.005 <= self.grid_step <= 0.1:
            raise InputError(f"grid step must be in [0.005, 0.1] m, got {self.grid_step!r}")


# --------------------------------------------------------------------------- the judge


def judge(
    relation: str,
    reference_model,
    object_model,
    pose,
    demo_tilts: Sequence[float],
) -> float:
    """The geometric judge: 1 good, 0.5 half, 0 wrong.

    good: the dataset's relation check names ``relation``, the object rests stably
    (`teachbot.imitation.is_stable`) and is tilted like a demo's object (within
    `teachbot.imitation.TILT_TOLERANCE`); half: the relation holds but the object would not
    stay put or is held differently from every demo; wrong: the relation does not hold.
    """
    from teachbot.datasets import classify_pose
    from teachbot.geometry import tilt_degrees
    from teachbot.imitation import TILT_TOLERANCE, is_stable

    if classify_pose(reference_model, object_model, pose) != relation:
        return 0.0
    tilt = float(tilt_degrees(pose.rotation_matrix[None])[0])
    tilted_like_a_demo = min(abs(tilt - t) for t in demo_tilts) <= TILT_TOLERANCE
    stable = is_stable(reference_model, object_model, pose)
    return 1.0 if stable and tilted_like_a_demo else 0.5


# --------------------------------------------------------------------------- results


@dataclass
class Placement:
    relation: str
    order: int
    method: str
    score: float
    loss: float | None
    seconds: float


@dataclass
class InteractiveResult:
    options: InteractiveOptions
    relations: list[str]
    placements: list[Placement] = field(default_factory=list)
    seconds: float = 0.0

    def table(self) -> list[dict[str, Any]]:
        """Per method: display name, mean score, standard error, count (Table II)."""
        from teachbot.metrics import DISPLAY_NAMES

        rows = []
        for method in self.options.methods:
            scores = np.array([p.score for p in self.placements if p.method == method])
            rows.append(
                {
                    "name": DISPLAY_NAMES.get(method, method),
                    "kind": method,
                    **score_statistics(scores),
                    "paper": PAPER_TABLE_II.get(method),
                }
            )
        return rows

    def to_json(self) -> dict[str, Any]:
        return {
            "judge": "geometric",
            "relations": len(self.relations),
            "orders": self.options.orders,
            "demos": self.options.demos,
            "seed": self.options.seed,
            "methods": self.table(),
            "per_relation": {
                relation: {
                    method: float(
                        np.mean(
                            [
                                p.score
                                for p in self.placements
                                if p.method == method and p.relation == relation
                            ]
                        )
                    )
                    for method in self.options.methods
                }
                for relation in self.relations
            },
            "seconds": round(self.seconds, 1),
        }


# --------------------------------------------------------------------------- the experiment


def fit_methods(
    methods: Sequence[str], X: np.ndarray, Y: np.ndarray, seed: int = 0, say=None
) -> dict[str, Any]:
    """A metric of each kind: baselines as they are, learned ones fitted on (X, Y)."""
    from teachbot.store.building import fit_prior

    fitted = {}
    for method in methods:
        began = time.perf_counter()
        fitted[method] = fit_prior(X, Y, kind=method, seed=seed)
        if say is not None:
            say(f"{method}: ready in {time.perf_counter() - began:.1f} s")
    return fitted


def _grid(step: float | None):
    if step is None:
        return None
    from teachbot.imitation import Grid

    return Grid(step=step)


def _held_out_scenes(dataset, relation: str) -> list[int]:
    """Indices of the dataset's held-out scenes of ``relation``."""
    return [
        i
        for i, (scene, held) in enumerate(zip(dataset.scenes, dataset.held_out, strict=True))
        if held and scene.relation == relation
    ]


def _place_and_judge(
    relation: str,
    models: tuple[Any, Any],
    demo_X: np.ndarray,
    tilts: Sequence[float],
    metric: Any,
    options: InteractiveOptions,
    grid,
) -> tuple[float, float | None]:
    """Search the object's best pose for the demos under ``metric`` and judge it.

    ``models``: the (reference, object) models.  Returns (score, loss of the best pose or
    ``None`` when the search found none).
    """
    from teachbot.imitation import SearchOptions, search_pose

    reference, obj = models
    search_options = SearchOptions.placement(  # as `teachbot teach` places
        preset=options.preset, leaf=options.leaf, grid=grid, seed=options.seed, top=1
    )
    search = search_pose(demo_X, metric, reference, obj, search_options, demo_tilts=tilts)
    best = search.best
    if best is None:
        return 0.0, None
    return judge(relation, reference, obj, best.pose, tilts), float(best.loss)


def run_interactive(
    options: InteractiveOptions = InteractiveOptions(),
    *,
    dataset=None,
    progress: Callable[[int, int], None] | None = None,
    message: Callable[[str], None] | None = None,
) -> InteractiveResult:
    """Run the interactive experiment with the geometric judge (see the module docstring)."""
    from teachbot.datasets import HELD_OUT_RELATIONS
    from teachbot.evaluation.generalize import choose_new_objects
    from teachbot.geometry import load_model
    from teachbot.store.building import relation_similarity

    started = time.perf_counter()

    say = timed_messages(message, started)
    dataset = dataset_or_default(dataset, options.seed, say)
    X = np.asarray(dataset.descriptors(preset=options.preset, leaf=options.leaf), dtype=float)
    base = [i for i, held in enumerate(dataset.held_out) if not held]
    Y = relation_similarity([dataset.scenes[i].relation for i in base])
    say(f"fitting {len(options.methods)} metrics on {len(base)} base scenes")
    metrics = fit_methods(options.methods, X[base], Y, options.seed, say)
    relations = list(options.relations or HELD_OUT_RELATIONS)
    result = InteractiveResult(options, relations)
    total = len(relations) * options.orders * len(options.methods)
    done = 0
    grid = _grid(options.grid_step)
    for relation in relations:
        index = _held_out_scenes(dataset, relation)
        scenes = [dataset.scenes[i] for i in index]
        reference_spec, object_spec, _ = choose_new_objects(relation, scenes, seed=options.seed)
        reference, obj = load_model(reference_spec), load_model(object_spec)
        say(f"{relation}: {reference_spec} + {object_spec}")
        for order in range(options.orders):
            rng = np.random.default_rng([options.seed, order, len(index)])
            chosen = rng.permutation(len(index))[: options.demos]
            demo_X = X[np.asarray(index)[chosen]]
            tilts = [scenes[i].object_tilt() for i in chosen]
            for method in options.methods:
                began = time.perf_counter()
                score, loss = _place_and_judge(
                    relation, (reference, obj), demo_X, tilts, metrics[method], options, grid
                )
                result.placements.append(
                    Placement(relation, order, method, score, loss, time.perf_counter() - began)
                )
                done += 1
                if progress is not None:
                    progress(done, total)
    result.seconds = time.perf_counter() - started
    return result
