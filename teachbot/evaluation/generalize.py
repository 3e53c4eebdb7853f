"""Generalizing a relation to new objects (paper §7.E).

For each of the five held-out relations: two new objects that none of the relation's
scenes uses, 75 candidate poses between them (15 realise the relation).  The relation's
30 held-out scenes are shown five at a time, in a random order: each five demos start a
teaching session (`teachbot.teaching.TeachingSession`) whose neighbour queries an oracle
answers (yes when the neighbour shows the demos' relation); the session decides between the
prior and a local metric (ε_NN < 0.77); the 75 candidates are ranked by the loss of paper
eq. 2 under the decided metric and scored by average precision.  The session is then saved
(the demos and labels join the database) and, after every relation had its turn, the prior
is re-learned from the whole database.  Six steps reach 30 demos per relation.  Everything
is averaged over random orders and relations, per metric.

Each (metric, order) runs in its own worker process on its own copy of a database, so
orders run in parallel on all cores.  Descriptors are computed once, up front.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET
from teachbot.errors import InputError
from teachbot.evaluation.generalize_result import (
    DEFAULT_LOSS,
    LOSSES,
    GeneralizeResult,
    StepRecord,
    average_precision,
    candidate_losses,
    feedback_gain,
    plot_generalize,
)
from teachbot.evaluation.running import dataset_or_default, timed_messages
from teachbot.geometry import DEFAULT_LEAF
from teachbot.scene import Scene

DEFAULT_METRICS = ("euclidean", "lmnn", "gb-lmnn", "chi2-lmnn")
STEPS = 6
DEMOS_PER_STEP = 5
NEIGHBOURS = 8
# Re-learning the prior after every step: a warm start from the previous prior with a
# smaller iteration budget.
# Keys a metric does not have are ignored (LMNN / χ²-LMNN: max_iter, max_outer; GB-LMNN:
# lmnn_max_iter, n_estimators).
FAST_RETRAIN = {"max_iter": 30, "max_outer": 2, "lmnn_max_iter": 30, "n_estimators": 20}

Progress = Callable[[int, int], None] | None

__all__ = [
    "DEFAULT_LOSS",
    "DEFAULT_METRICS",
    "LOSSES",
    "GeneralizeOptions",
    "GeneralizeResult",
    "RelationTask",
    "StepRecord",
    "average_precision",
    "build_tasks",
    "candidate_losses",
    "choose_new_objects",
    "feedback_gain",
    "plot_generalize",
    "retrain_prior",
    "run_generalize",
]


# --------------------------------------------------------------------------- scoring


# --------------------------------------------------------------------------- the setup


@dataclass
class RelationTask:
    """One held-out relation: its scenes (demos) and the candidates between two new objects."""

    relation: str
    scenes: list[Scene]
    descriptors: np.ndarray  # (30, K)
    reference_model: str
    object_model: str
    candidate_descriptors: np.ndarray  # (75, K)
    correct: np.ndarray  # (75,) bool
    candidate_poses: list = field(default_factory=list)  # (75,) Pose, for --feedback


def _kind_counts(models: Sequence[str]) -> list[str]:
    from teachbot.datasets.objects import object_kind

    kinds: dict[str, int] = {}
    for model in models:
        kind = object_kind(model)
        if kind is not None:
            kinds[kind] = kinds.get(kind, 0) + 1
    return sorted(kinds, key=lambda k: -kinds[k])


def choose_new_objects(
    relation: str, scenes: Sequence[Scene], seed: int = 0
) -> tuple[str, str, list]:
    """Two library objects unused by ``scenes`` for which the relation's candidates exist.

    The dataset's reserved pair for the relation comes first (`GENERALIZATION_PAIRS`, when
    none of ``scenes`` uses it); then a reference of the kind most demos use as reference
    (e.g. a container for "inside") and an object of the kind most demos place; objects of
    other kinds are tried when no unused one of the preferred kind admits the relation.

    Returns
    -------
    (reference spec, object spec, candidates from `datasets.candidate_poses`)
    """
    from teachbot.datasets import HOUSEHOLD_OBJECTS, candidate_poses
    from teachbot.datasets.objects import model_family, object_kind
    from teachbot.geometry import load_model

    # Families: a demo's instance builtin:cup@… uses the cup.
    used = {model_family(s.reference.model) for s in scenes}
    used |= {model_family(s.object.model) for s in scenes}
    unused = [name for name in HOUSEHOLD_OBJECTS if name not in used]

    def ranked(kinds: list[str]) -> list[str]:
        rank = {kind: i for i, kind in enumerate(kinds)}
        return sorted(unused, key=lambda n: (rank.get(object_kind(n), len(rank)), n))

    references = ranked(_kind_counts([s.reference.model for s in scenes]))
    objects = ranked(_kind_counts([s.object.model for s in scenes]))
    pairs = [(r, o) for r in references for o in objects]
    # The dataset reserves a pair per held-out relation that its scenes never use.
    try:
        from teachbot.datasets.synthetic import GENERALIZATION_PAIRS
    except ImportError:
        GENERALIZATION_PAIRS = {}
    reserved = GENERALIZATION_PAIRS.get(relation)
    if reserved is not None and not set(reserved) & used:
        pairs.insert(0, tuple(reserved))
    failures = []
    for reference, obj in pairs:
        if obj == reference:
            continue
        try:
            candidates = candidate_poses(
                relation,
                load_model(f"builtin:{reference}"),
                load_model(f"builtin:{obj}"),
                seed=seed,
            )
        except NotImplementedError:
            raise
        except (InputError, ValueError, RuntimeError) as exc:
            failures.append(f"{reference}/{obj}: {exc}")
            continue
        if any(bool(ok) for _, ok in candidates):
            return f"builtin:{reference}", f"builtin:{obj}", candidates
    raise RuntimeError(f"no unused object pair admits '{relation}' ({len(failures)} tried)")


def build_tasks(
    dataset, preset: str = DEFAULT_PRESET, leaf: float = DEFAULT_LEAF, seed: int = 0
) -> list[RelationTask]:
    """The five held-out relations with their scenes, new objects and candidates."""
    from teachbot.datasets import HELD_OUT_RELATIONS
    from teachbot.geometry import load_model
    from teachbot.imitation import describe_poses_of

    X = np.asarray(dataset.descriptors(preset=preset, leaf=leaf), dtype=float)
    tasks = []
    for relation in HELD_OUT_RELATIONS:
        index = [
            i
            for i, (scene, held) in enumerate(zip(dataset.scenes, dataset.held_out, strict=True))
            if held and scene.relation == relation
        ]
        if not index:
            raise RuntimeError(f"the dataset has no held-out scenes of '{relation}'")
        scenes = [dataset.scenes[i] for i in index]
        reference, obj, candidates = choose_new_objects(relation, scenes, seed=seed)
        poses = [pose for pose, _ in candidates]
        tasks.append(
            RelationTask(
                relation=relation,
                scenes=scenes,
                descriptors=X[index],
                reference_model=reference,
                object_model=obj,
                candidate_descriptors=describe_poses_of(
                    load_model(reference), load_model(obj), poses, preset, leaf
                ),
                correct=np.array([bool(ok) for _, ok in candidates]),
                candidate_poses=poses,
            )
        )
    return tasks


# --------------------------------------------------------------------------- metrics


def _fit(kind: str, X: np.ndarray, Y: np.ndarray, seed: int, params: dict[str, Any] | None = None):
    from teachbot.metrics import make_metric

    metric = make_metric(kind)
    available = metric.get_params() if hasattr(metric, "get_params") else {}
    settings = {k: v for k, v in (params or {}).items() if k in available}
    if "random_state" in available:
        settings["random_state"] = seed
    if settings:
        metric.set_params(**settings)
    return metric.fit(X, Y)


def _is_baseline(kind: str) -> bool:
    return kind not in ("lmnn", "gb-lmnn", "chi2-lmnn")


def retrain_prior(kind: str, previous, X: np.ndarray, Y: np.ndarray, seed: int, fast: bool = True):
    """Re-learn the prior of ``kind`` on the whole database (X, Y).

    Baselines need no learning.  ``fast``: LMNN and χ²-LMNN start from the previous prior's
    map (``init``) with a smaller iteration budget (`FAST_RETRAIN`); GB-LMNN is fitted
    afresh with that budget (a warm start would stack trees step after step).
    """
    if _is_baseline(kind):
        return previous
    if not fast:
        return _fit(kind, X, Y, seed)
    params = dict(FAST_RETRAIN)
    if kind in ("lmnn", "chi2-lmnn") and hasattr(previous, "L_"):
        params["init"] = previous
    return _fit(kind, X, Y, seed, params)


# --------------------------------------------------------------------------- one order


@dataclass(frozen=True)
class GeneralizeOptions:
    """How the experiment runs.

    Attributes
    ----------
    metrics : metric kinds (`teachbot.metrics.METRIC_NAMES`).
    orders : random orders of the demos; more orders, less variance, more time.
    seed : seeds the orders, the candidates and the learned metrics.
    preset, leaf : the descriptor's preset and voxel leaf (m).
    steps, per_step : steps × demos per step (paper: 6 × 5 = 30 demos per relation).
    neighbours : Q, neighbours per demo.
    workers : processes over (metric, order) jobs; None: all cores.
    fast_retrain : re-learn the prior warm-started with a small budget (see `retrain_prior`).
    loss : how the candidates are ranked (`LOSSES`, `candidate_losses`).
    feedback : also run every metric with the oracle scoring each session's best candidate
        (`teachbot.evaluation.feedback`), on the same orders; those runs are reported as
        ``KIND+feedback``.
    """

    metrics: tuple[str, ...] = DEFAULT_METRICS
    orders: int = 50
    seed: int = 0
    preset: str = DEFAULT_PRESET
    leaf: float = DEFAULT_LEAF
    steps: int = STEPS
    per_step: int = DEMOS_PER_STEP
    neighbours: int = NEIGHBOURS
    workers: int | None = None
    fast_retrain: bool = True
    feedback: bool = False
    loss: str = DEFAULT_LOSS

    def __post_init__(self) -> None:
        object.__setattr__(self, "metrics", tuple(self.metrics))
        if self.loss not in LOSSES:
            raise InputError(f"--loss must be one of {', '.join(LOSSES)}, got {self.loss!r}")
        for name in ("orders", "steps", "per_step", "neighbours"):
            if getattr(self, name) < 1:
                raise InputError(f"--{name} must be at least 1, got {getattr(self, name)}")
        if self.workers is not None and self.workers < 1:
            raise InputError(f"--workers must be at least 1, got {self.workers}")
        if not self.metrics:
            raise InputError("--metrics needs at least one metric name")

    @property
    def demos(self) -> list[int]:
        """Cumulative demos per relation after each step."""
        return [self.per_step * (s + 1) for s in range(self.steps)]

    @property
    def variants(self) -> tuple[bool, ...]:
        """Without feedback, and with it under ``feedback``."""
        return (False, True) if self.feedback else (False,)

    @property
    def names(self) -> list[str]:
        """The runs' names: each metric kind, then ``KIND+feedback`` under ``feedback``."""
        from teachbot.evaluation.feedback import variant_name

        return [variant_name(kind, f) for kind in self.metrics for f in self.variants]


@dataclass
class _Job:
    kind: str
    order: int
    template: Path
    workdir: Path
    tasks: list[RelationTask]
    options: GeneralizeOptions
    feedback: bool = False  # the oracle scores each session's best candidate

    @property
    def name(self) -> str:
        """The name its records carry: the kind, ``KIND+feedback`` under feedback."""
        from teachbot.evaluation.feedback import variant_name

        return variant_name(self.kind, self.feedback)


def _run_order(job: _Job) -> tuple[list[StepRecord], dict[str, float]]:
    """One random order of demos for one metric kind, on a private copy of the database."""
    from teachbot.store import Store

    options = job.options
    path = job.workdir / f"{job.name}-{job.order}.sqlite"
    shutil.copyfile(job.template, path)
    rng = np.random.default_rng([options.seed, job.order])  # the same orders for every metric
    orders = {t.relation: rng.permutation(len(t.scenes)) for t in job.tasks}
    records: list[StepRecord] = []
    timing = {"sessions": 0.0, "retrain": 0.0}
    with Store.open(path, create=False) as store:
        for step in range(options.steps):
            for task in job.tasks:
                chosen = orders[task.relation][
                    step * options.per_step : (step + 1) * options.per_step
                ]
                if len(chosen) == 0:
                    continue
                records.append(_session_step(store, job, task, chosen, step))
                timing["sessions"] += records[-1].seconds
            if step < options.steps - 1 and not _is_baseline(job.kind):
                began = time.perf_counter()
                _relearn_prior(store, job.kind, options, step)
                timing["retrain"] += time.perf_counter() - began
    path.unlink(missing_ok=True)
    return records, timing


def _session_step(
    store, job: _Job, task: RelationTask, chosen: np.ndarray, step: int
) -> StepRecord:
    """One teaching session on the ``chosen`` demos, the oracle answering; its AP.

    Under ``job.feedback`` the oracle also scores the best-ranked candidate
    (`teachbot.evaluation.feedback.oracle_feedback`) before the session is saved.
    """
    from teachbot.evaluation.feedback import oracle_feedback
    from teachbot.teaching import TeachingSession

    began = time.perf_counter()
    session = TeachingSession.start(
        store,
        task.relation,
        "oracle",
        [task.scenes[i] for i in chosen],
        job.options.neighbours,
        descriptors=task.descriptors[chosen],
        leaf=job.options.leaf,
    )
    while (query := session.current) is not None:
        session.answer(query.scene.relation == task.relation)
    decision = session.decide()
    losses = candidate_losses(
        task.descriptors[chosen], decision.metric, task.candidate_descriptors, job.options.loss
    )
    if job.feedback:
        oracle_feedback(
            session,
            decision.metric_id,
            task.reference_model,
            task.object_model,
            task.candidate_poses,
            losses,
            task.correct,
        )
    session.finish()
    return StepRecord(
        job.name,
        job.order,
        step,
        task.relation,
        average_precision(losses, task.correct),
        decision.eps_nn,
        bool(decision.use_prior),
        time.perf_counter() - began,
    )


def _relearn_prior(store, kind: str, options: GeneralizeOptions, step: int) -> None:
    """The prior re-learned from the whole database after ``step``.

    The labels are read sparse, and scored placements weigh more than the other labels
    (`teachbot.placements.weigh_placements`).
    """
    from teachbot.placements import weigh_placements

    _, previous = store.prior_metric()
    ids = store.scene_ids(in_database=True)
    X = store.descriptors(ids, options.preset, options.leaf)
    Y = weigh_placements(store, ids, store.labels(ids))
    prior = retrain_prior(kind, previous, X, Y, options.seed, options.fast_retrain)
    store.add_metric(
        prior, prior=True, preset=options.preset, note=f"re-learned after step {step + 1}"
    )


def _base_database(path: Path, scenes, X, preset, leaf) -> None:
    """The database D of the base scenes and their labels, with a Euclidean prior."""
    from teachbot.metrics import baseline
    from teachbot.store import Store
    from teachbot.store.building import populate

    with Store.create_empty(path) as store:
        populate(store, scenes, X, baseline("euclidean"), preset=preset, leaf=leaf)


def _template(kind: str, path: Path, base: Path, X, Y, preset, seed) -> None:
    """A copy of the base database whose prior is a metric of ``kind`` fitted on it."""
    from teachbot.store import Store

    shutil.copyfile(base, path)
    if kind == "euclidean":
        return
    with Store.open(path, create=False) as store:
        store.add_metric(_fit(kind, X, Y, seed), prior=True, preset=preset, note=f"{kind} prior")


def run_generalize(
    options: GeneralizeOptions | None = None,
    *,
    dataset=None,
    progress: Progress = None,
    message: Callable[[str], None] | None = None,
) -> GeneralizeResult:
    """Run the generalization experiment.

    Parameters
    ----------
    options : GeneralizeOptions, optional
        Metrics, orders, seed, steps …; default: the paper's setup, 50 orders.
    dataset : a `teachbot.datasets.Dataset` (default: `default_dataset(options.seed)`).
    progress : ``progress(done, total)`` over (metric, order) jobs.
    message : ``message(text)`` for stage descriptions.

    With ``options.feedback`` every metric also runs with the oracle scoring each session's
    best candidate, on the same orders; those runs are named ``KIND+feedback`` in the result.
    """
    options = GeneralizeOptions() if options is None else options
    started = time.perf_counter()

    say = timed_messages(message, started)
    dataset = dataset_or_default(dataset, options.seed, say)
    tasks = _tasks(dataset, options, say)
    with tempfile.TemporaryDirectory(prefix="teachbot-generalize-") as tmp:
        jobs, timings = _jobs(Path(tmp), dataset, tasks, options, say)
        records = _run_jobs(jobs, timings, options, progress, say)
    records.sort(key=lambda r: (r.kind, r.order, r.step, r.relation))
    return GeneralizeResult(
        metrics=options.names,
        relations=[t.relation for t in tasks],
        objects={t.relation: (t.reference_model, t.object_model) for t in tasks},
        demos=options.demos,
        records=records,
        orders=options.orders,
        seed=options.seed,
        seconds=time.perf_counter() - started,
        timings=timings,
        loss=options.loss,
        preset=options.preset,
    )


def _tasks(dataset, options: GeneralizeOptions, say: Callable[[str], None]) -> list[RelationTask]:
    """The held-out relations' tasks, checked to hold enough scenes for every step."""
    say("describing the held-out scenes and the candidate poses")
    tasks = build_tasks(dataset, options.preset, options.leaf, options.seed)
    for task in tasks:
        say(
            f"  {task.relation}: {task.reference_model} + {task.object_model}, "
            f"{len(task.scenes)} scenes, "
            f"{int(task.correct.sum())}/{len(task.correct)} correct candidates"
        )
    if options.steps * options.per_step > min(len(t.scenes) for t in tasks):
        raise InputError(
            f"{options.steps} steps × {options.per_step} demos exceed the held-out scenes"
            " per relation"
        )
    return tasks


def _jobs(
    workdir: Path,
    dataset,
    tasks: list[RelationTask],
    options: GeneralizeOptions,
    say: Callable[[str], None],
) -> tuple[list[_Job], dict[str, dict[str, float]]]:
    """The base database, a template with each kind's prior, and a job per run and order.

    A run is a metric kind, and under ``options.feedback`` that kind with feedback too: both
    start from the same template (the prior is learnt once) and go through the same orders.
    """
    from teachbot.evaluation.feedback import variant_name
    from teachbot.store.building import relation_similarity

    base = [i for i, held in enumerate(dataset.held_out) if not held]
    base_scenes = [dataset.scenes[i] for i in base]
    X = np.asarray(dataset.descriptors(preset=options.preset, leaf=options.leaf), dtype=float)
    X_base = X[base]
    Y_base = relation_similarity([s.relation for s in base_scenes])
    say(f"writing the database of {len(base_scenes)} base scenes")
    base_db = workdir / "base.sqlite"
    _base_database(base_db, base_scenes, X_base, options.preset, options.leaf)
    jobs, timings = [], {}
    for kind in options.metrics:
        began = time.perf_counter()
        say(f"learning the {kind} prior on {len(base_scenes)} base scenes")
        template = workdir / f"{kind}.template.sqlite"
        _template(kind, template, base_db, X_base, Y_base, options.preset, options.seed)
        prior_seconds = round(time.perf_counter() - began, 2)
        for feedback in options.variants:
            name = variant_name(kind, feedback)
            timings[name] = {"prior": prior_seconds, "sessions": 0.0, "retrain": 0.0}
            jobs += [
                _Job(kind, o, template, workdir, tasks, options, feedback)
                for o in range(options.orders)
            ]
    return jobs, timings


def _run_jobs(
    jobs: list[_Job],
    timings: dict[str, dict[str, float]],
    options: GeneralizeOptions,
    progress: Progress,
    say: Callable[[str], None],
) -> list[StepRecord]:
    """Every job in worker processes; their records, their times added to ``timings``."""
    workers = options.workers or max(1, os.cpu_count() or 1)
    say(f"running {len(jobs)} (metric, order) runs on {workers} processes")
    records: list[StepRecord] = []
    done = 0
    if progress is not None:
        progress(0, len(jobs))
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        # The slowest kinds first, so that the processes finish together.
        cost = {"gb-lmnn": 0, "chi2-lmnn": 1, "lmnn": 2}
        jobs = sorted(jobs, key=lambda job: (cost.get(job.kind, 3), job.order))
        pending = {pool.submit(_run_order, job) for job in jobs}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                job_records, timing = future.result()
                records += job_records
                if job_records:
                    name = job_records[0].kind  # the run's name, KIND+feedback under feedback
                    for key, value in timing.items():
                        timings[name][key] = round(timings[name][key] + value, 2)
                done += 1
                if progress is not None:
                    progress(done, len(jobs))
    return records
