"""The interactive experiment (paper §7.F, Table II) with an oracle teacher and a geometric judge.

The paper's protocol: a teacher demonstrates a relation three times and answers the
neighbour queries of a session; the session decides whether the prior metric generalizes
(ε_NN ≥ 77 %) or learns a local metric on D*; the metric then reproduces a scene left out
of the demos — the best pose of its objects found by the sample-based search — and the
teacher scores each metric's result 1 / 0.5 / 0, blind and in random order.

Here, for each held-out relation and each random order: ``demos`` of the relation's
held-out scenes are the demos, the next scene of the order is the left-out scene whose two
objects are placed, its reference lying or leaning as it does there
(``objects="reserved"``: the relation's reserved pair, upright,
`generalize.choose_new_objects`, instead).  Every metric has its own session on its own
database (the base scenes and a prior of that kind fitted on them), the oracle answering
(yes when the neighbour shows the relation), so the session decides per metric.  The
search's poses and descriptors are computed once per (relation, order) and every decided
metric searches them as `teachbot teach` does, the demos' contacts matched
(`teachbot.evaluation.shared_search`).  The judge
(`teachbot.evaluation.interactive_judge`): good = the dataset's relation check names the
relation, the object is at rest and tilted like a demo's; half = the relation holds but
not at rest or not at a demo's tilt; wrong otherwise.

People judge with their eyes, not with these checks, so the figures answer "does the
metric find the relation" rather than "does it look right"; `teachbot study` collects the
latter.
"""

from __future__ import annotations

import multiprocessing
import shutil
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET
from teachbot.errors import InputError
from teachbot.evaluation.interactive_job import Job, Outcome, close_stores, run_job, start_worker
from teachbot.evaluation.interactive_judge import judge, verdict
from teachbot.evaluation.running import dataset_or_default, timed_messages
from teachbot.geometry import DEFAULT_LEAF
from teachbot.study import PAPER_METHODS, PAPER_TABLE_II, score_statistics

__all__ = [
    "DEMOS",
    "ORDERS",
    "SEARCHES",
    "InteractiveOptions",
    "InteractiveResult",
    "judge",
    "run_interactive",
    "verdict",
]

DEMOS = 3  # the paper used three of each teacher's five demonstrations
ORDERS = 10
WORKERS = 2
NEIGHBOURS = 8
OBJECTS = ("left-out", "reserved")
#: How the shared search looks for poses (the default, ``placement``, chosen on a dev seed:
#: README, "The interactive experiment"):
#: ``resting``: the placement search without the tilt constraint — the grid × the paper's
#: rotations, and every resting orientation (standing, lying, upside down) at a few yaws on
#: the same grid and in the rest pass, settled onto a support and stable; the metric
#: chooses the orientation.
#: ``placement``: `teachbot teach`'s (`SearchOptions.placement`): only the demos' tilts, the
#: rest pass (dropped onto the reference, leaning on it) and the demos' contacts.
#: ``paper``: the paper's (`SearchOptions.paper`): the grid × 10 rotations, collision-free.
SEARCHES = ("placement", "resting", "paper")
RESTING_TILTS = (0.0, 90.0, 180.0)
RESTING_YAWS = 4


@dataclass(frozen=True)
class InteractiveOptions:
    """What `run_interactive` does.

    Attributes
    ----------
    methods : metric kinds (`teachbot.metrics.METRIC_NAMES`).
    orders : random orders (demo sets and a left-out scene) per relation.
    demos : demos per set.
    seed : seeds the dataset, the orders, the search's rotations and the learned metrics.
    grid_step : pose-search grid step (m); ``None``: the default grid.
    relations : held-out relations to run (default: all five).
    workers : processes over (relation, order) jobs.
    objects : ``left-out`` (the objects of a left-out scene) or ``reserved``.
    search : one of `SEARCHES`.
    neighbours : Q, neighbours per demo.
    """

    methods: tuple[str, ...] = PAPER_METHODS
    orders: int = ORDERS
    demos: int = DEMOS
    seed: int = 0
    grid_step: float | None = None
    preset: str = DEFAULT_PRESET
    leaf: float = DEFAULT_LEAF
    relations: tuple[str, ...] | None = None
    workers: int = WORKERS
    objects: str = "left-out"
    search: str = "placement"
    neighbours: int = NEIGHBOURS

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
        _check_count("--orders", self.orders, 100)
        _check_count("--demos", self.demos, 29)
        _check_count("--workers", self.workers, 64)
        _check_count("neighbours", self.neighbours, 50)
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**32:
            raise InputError(f"--seed must be an integer in [0, 2**32), got {self.seed!r}")
        unknown = [m for m in self.methods if m not in METRIC_NAMES]
        if unknown or not self.methods:
            raise InputError(
                f"unknown metric {', '.join(unknown) or '(none)'}"
                f" (known: {', '.join(METRIC_NAMES)})"
            )
        if self.grid_step is not None and not 0.005 <= self.grid_step <= 0.1:
            raise InputError(f"--grid-step must be in [0.005, 0.1] m, got {self.grid_step!r}")
        if self.objects not in OBJECTS:
            raise InputError(f"--objects must be one of {', '.join(OBJECTS)}, got {self.objects!r}")
        if self.search not in SEARCHES:
            raise InputError(f"--search must be one of {', '.join(SEARCHES)}, got {self.search!r}")

    def search_options(self):
        """The `SearchOptions` of ``search`` (with ``grid_step``, ``preset``, ``leaf``)."""
        from teachbot.imitation import Grid, SearchOptions

        grid = None if self.grid_step is None else Grid(step=self.grid_step)
        common = {"preset": self.preset, "leaf": self.leaf, "grid": grid, "seed": self.seed}
        if self.search == "paper":
            return SearchOptions.paper(**common)
        if self.search == "placement":
            return SearchOptions.placement(**common)
        return SearchOptions.placement(match_tilt=False, upright_yaws=RESTING_YAWS, **common)


def _check_count(name: str, value: Any, most: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= most:
        raise InputError(f"{name} must be between 1 and {most}, got {value!r}")


# --------------------------------------------------------------------------- results


@dataclass
class Placement:
    """One metric's judged placement for one (relation, order)."""

    relation: str
    order: int
    method: str
    score: float
    loss: float | None
    eps_nn: float
    prior_kept: bool
    shown: str | None  # the relation the placed pose shows (None: none of them)
    tilt: float | None


@dataclass
class InteractiveResult:
    options: InteractiveOptions
    relations: list[str]
    placements: list[Placement] = field(default_factory=list)
    objects: dict[str, list[tuple[str, str]]] = field(default_factory=dict)
    reference_tilts: dict[str, list[float]] = field(default_factory=dict)  # ° from upright
    seconds: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)

    def scores(self, method: str, relation: str | None = None) -> np.ndarray:
        return np.array(
            [
                p.score
                for p in self.placements
                if p.method == method and (relation is None or p.relation == relation)
            ]
        )

    def table(self) -> list[dict[str, Any]]:
        """Per method: display name, mean score, standard error, count (Table II)."""
        from teachbot.metrics import DISPLAY_NAMES

        euclidean = self.scores("euclidean") if "euclidean" in self.options.methods else None
        rows = []
        for method in self.options.methods:
            scores = self.scores(method)
            row = {
                "name": DISPLAY_NAMES.get(method, method),
                "kind": method,
                **score_statistics(scores),
                "paper": PAPER_TABLE_II.get(method),
                "local": int(sum(not p.prior_kept for p in self.placements if p.method == method)),
            }
            if euclidean is not None and len(scores) == len(euclidean) and len(scores):
                # Paired by (relation, order): every metric placed the same objects.
                diff = scores - euclidean
                sem = float(np.std(diff, ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else 0.0
                row["minus_euclidean"] = round(float(diff.mean()), 4)
                row["minus_euclidean_sem"] = round(sem, 4)
            rows.append(row)
        return rows

    def to_json(self) -> dict[str, Any]:
        return {
            "judge": "geometric",
            "relations": len(self.relations),
            "orders": self.options.orders,
            "demos": self.options.demos,
            "seed": self.options.seed,
            "search": self.options.search,
            "objects": self.options.objects,
            "preset": self.options.preset,
            "methods": self.table(),
            "per_relation": {
                relation: {
                    method: round(float(np.mean(self.scores(method, relation))), 4)
                    for method in self.options.methods
                }
                for relation in self.relations
            },
            "new_objects": self.objects,
            "reference_tilts": self.reference_tilts,
            "placements": [
                {
                    "relation": p.relation,
                    "order": p.order,
                    "method": p.method,
                    "score": p.score,
                    "shown": p.shown,
                    "tilt": None if p.tilt is None else round(p.tilt, 1),
                    "eps_nn": round(p.eps_nn, 4),
                    "prior_kept": p.prior_kept,
                }
                for p in self.placements
            ],
            "seconds": round(self.seconds, 1),
            "timings": {k: round(v, 1) for k, v in self.timings.items()},
        }


# --------------------------------------------------------------------------- the experiment


def _held_out_scenes(dataset, relation: str) -> list[int]:
    """Indices of the dataset's held-out scenes of ``relation``."""
    return [
        i
        for i, (scene, held) in enumerate(zip(dataset.scenes, dataset.held_out, strict=True))
        if held and scene.relation == relation
    ]


def _templates(
    workdir: Path, dataset, X: np.ndarray, options: InteractiveOptions, say
) -> dict[str, Path]:
    """Per metric kind, a database of the base scenes whose prior is of that kind."""
    from teachbot.metrics import baseline
    from teachbot.store import Store
    from teachbot.store.building import fit_prior, populate, relation_similarity

    base = [i for i, held in enumerate(dataset.held_out) if not held]
    scenes = [dataset.scenes[i] for i in base]
    Y = relation_similarity([s.relation for s in scenes])
    say(f"writing the database of {len(base)} base scenes")
    plain = workdir / "base.sqlite"
    with Store.create_empty(plain) as store:
        populate(
            store, scenes, X[base], baseline("euclidean"), preset=options.preset, leaf=options.leaf
        )
    templates = {}
    for method in options.methods:
        began = time.perf_counter()
        path = templates[method] = workdir / f"{method}.template.sqlite"
        shutil.copyfile(plain, path)
        if method == "euclidean":
            continue
        prior = fit_prior(X[base], Y, kind=method, seed=options.seed)
        with Store.open(path, create=False) as store:
            store.add_metric(prior, prior=True, preset=options.preset, note=f"{method} prior")
        say(f"{method} prior ready in {time.perf_counter() - began:.1f} s")
    return templates


def _jobs(
    dataset, X: np.ndarray, options: InteractiveOptions, relations: list[str], workdir, templates
) -> list[Job]:
    """One job per (relation, order): the order's demos and the objects to place."""
    from teachbot.datasets import HELD_OUT_RELATIONS
    from teachbot.datasets.relations import reference_tilt
    from teachbot.evaluation.generalize import choose_new_objects

    search = options.search_options()
    resting = options.search == "resting"
    jobs = []
    for relation in relations:
        # Seeded by the relation's place among all held-out ones: a run of some relations
        # gives them the orders the full run gives them.
        r = HELD_OUT_RELATIONS.index(relation)
        index = np.asarray(_held_out_scenes(dataset, relation))
        if len(index) <= options.demos:
            raise InputError(
                f"'{relation}' has {len(index)} held-out scenes: too few for"
                f" {options.demos} demos and a left-out scene"
            )
        scenes = [dataset.scenes[i] for i in index]
        reserved = None
        if options.objects == "reserved":
            reserved = choose_new_objects(relation, scenes, seed=options.seed)[:2]
        for order in range(options.orders):
            rng = np.random.default_rng([options.seed, r, order])
            chosen = rng.permutation(len(index))
            demos, left_out = chosen[: options.demos], scenes[chosen[options.demos]]
            reference, obj = reserved or (left_out.reference.model, left_out.object.model)
            # The left-out scene's reference lies or leans as it does there (one scene in
            # four): upright, a lying milk carton's gabled top could hold nothing.
            tilt = None if reserved else reference_tilt(left_out)
            jobs.append(
                Job(
                    relation=relation,
                    order=order,
                    demos=[scenes[i] for i in demos],
                    demo_X=X[index[demos]],
                    reference=reference,
                    object=obj,
                    reference_tilt=tilt,
                    methods=tuple(options.methods),
                    templates=templates,
                    workdir=workdir,
                    search=search,
                    upright_tilts=RESTING_TILTS if resting else None,
                    upright_on_grid=resting,
                    neighbours=options.neighbours,
                    leaf=options.leaf,
                )
            )
    return jobs


def run_interactive(
    options: InteractiveOptions = InteractiveOptions(),
    *,
    dataset=None,
    progress: Callable[[int, int], None] | None = None,
    message: Callable[[str], None] | None = None,
) -> InteractiveResult:
    """Run the interactive experiment with the geometric judge (see the module docstring).

    ``progress(done, total)`` counts (relation, order) jobs; ``message(text)`` tells the
    stages.
    """
    from teachbot.datasets import HELD_OUT_RELATIONS
    from teachbot.geometry import tilt_degrees

    started = time.perf_counter()
    say = timed_messages(message, started)
    dataset = dataset_or_default(dataset, options.seed, say)
    X = np.asarray(dataset.descriptors(preset=options.preset, leaf=options.leaf), dtype=float)
    relations = list(options.relations or HELD_OUT_RELATIONS)
    result = InteractiveResult(options, relations)
    with tempfile.TemporaryDirectory(prefix="teachbot-interactive-") as tmp:
        workdir = Path(tmp)
        templates = _templates(workdir, dataset, X, options, say)
        jobs = _jobs(dataset, X, options, relations, workdir, templates)
        for job in jobs:
            result.objects.setdefault(job.relation, []).append((job.reference, job.object))
            result.reference_tilts.setdefault(job.relation, []).append(
                0.0
                if job.reference_tilt is None
                else round(float(tilt_degrees(job.reference_tilt)), 1)
            )
        say(f"{len(jobs)} (relation, order) jobs on {options.workers} processes")
        outcomes = _run_jobs(jobs, options.workers, progress)
    for outcome in sorted(outcomes, key=lambda o: (relations.index(o.relation), o.order)):
        for item in outcome.placements:
            result.placements.append(
                Placement(
                    outcome.relation,
                    outcome.order,
                    item["method"],
                    item["score"],
                    item["loss"],
                    item["eps_nn"],
                    item["prior_kept"],
                    item["shown"],
                    item["tilt"],
                )
            )
        for key, value in outcome.timings.items():
            result.timings[key] = result.timings.get(key, 0.0) + value
    result.seconds = time.perf_counter() - started
    return result


def _run_jobs(
    jobs: list[Job], workers: int, progress: Callable[[int, int], None] | None
) -> list[Outcome]:
    """The jobs in this process (one worker) or in ``workers`` spawned processes."""
    outcomes: list[Outcome] = []
    if progress is not None:
        progress(0, len(jobs))
    if workers == 1:
        try:
            for job in jobs:
                outcomes.append(run_job(job))
                if progress is not None:
                    progress(len(outcomes), len(jobs))
        finally:
            close_stores()
        return outcomes
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=start_worker, initargs=(1,)
    ) as pool:
        pending = {pool.submit(run_job, job) for job in jobs}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                outcomes.append(future.result())
                if progress is not None:
                    progress(len(outcomes), len(jobs))
    return outcomes
