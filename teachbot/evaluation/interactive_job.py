"""One (relation, order) of the interactive experiment, as a worker process runs it.

For the order's demos, every metric has its own teaching session on its own database
(base scenes, a prior of that kind): the oracle answers the neighbour queries, the session
decides (ε_NN against 77 %: the prior kept, or a local metric of that kind learned on D*),
and the decided metric ranks the poses of one search shared by all metrics
(`teachbot.evaluation.shared_search`).  Each metric's best pose is judged by
`teachbot.evaluation.interactive_judge.verdict`.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.scene import Scene

# Per process: each template's private copy, opened once (key: the template's path).
_STORES: dict[str, Any] = {}


@dataclass
class Job:
    """What a worker needs for one (relation, order)."""

    relation: str
    order: int
    demos: list[Scene]
    demo_X: np.ndarray
    reference: str  # model specs of the new objects
    object: str
    reference_tilt: np.ndarray | None  # (3, 3): the reference lies or leans as in its scene
    methods: tuple[str, ...]
    templates: dict[str, Path]
    workdir: Path
    search: Any  # SearchOptions
    upright_tilts: tuple[float, ...] | None
    upright_on_grid: bool
    neighbours: int
    leaf: float


@dataclass
class Outcome:
    """Each metric's judged placement for one job, and where the time went."""

    relation: str
    order: int
    placements: list[dict[str, Any]] = field(default_factory=list)
    poses: int = 0
    checked: int = 0
    timings: dict[str, float] = field(default_factory=dict)


def start_worker(threads: int | None) -> None:
    """Process initialiser: at most ``threads`` threads for the descriptor kernel."""
    if threads is None:
        return
    try:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    except ImportError:  # the numpy path has no threads of its own
        pass


def _store(method: str, job: Job):
    """This process's database of ``method`` (a private copy of the template)."""
    from teachbot.store import Store

    template = str(job.templates[method])
    store = _STORES.get(template)
    if store is None:
        path = job.workdir / f"{method}-{os.getpid()}.sqlite"
        shutil.copyfile(template, path)
        store = _STORES[template] = Store.open(path, create=False)
    return store


def close_stores() -> None:
    """Close this process's copies (after jobs run in the calling process)."""
    while _STORES:
        _, store = _STORES.popitem()
        store.close()


def decided_metric(store, job: Job) -> tuple[Any, float, bool]:
    """An oracle teaching session on ``store``: (decided metric, ε_NN, prior kept).

    The oracle answers yes when a neighbour shows the job's relation.  The session is left
    unfinished: its demos never join the database, so every order starts from the same D.
    """
    from teachbot.teaching import TeachingSession

    session = TeachingSession.start(
        store,
        job.relation,
        "oracle",
        job.demos,
        job.neighbours,
        descriptors=job.demo_X,
        leaf=job.leaf,
    )
    while (query := session.current) is not None:
        session.answer(query.scene.relation == job.relation)
    decision = session.decide()
    return decision.metric, float(decision.eps_nn), bool(decision.use_prior)


def run_job(job: Job) -> Outcome:
    """Every metric's session, ranking and verdict for one (relation, order)."""
    from teachbot.evaluation.interactive_judge import verdict
    from teachbot.evaluation.shared_search import SharedSearch
    from teachbot.geometry import load_model
    from teachbot.imitation.contact import scene_contact

    outcome = Outcome(job.relation, job.order)
    timings = outcome.timings
    began = time.perf_counter()
    reference, obj = load_model(job.reference), load_model(job.object)
    if job.reference_tilt is not None:
        reference = reference.resting_turned(job.reference_tilt)
    tilts = [scene.object_tilt() for scene in job.demos]
    contacts = [scene_contact(scene) for scene in job.demos] if job.search.match_contact else None
    search = SharedSearch(
        reference,
        obj,
        job.search,
        tilts,
        demo_contacts=contacts,
        upright_tilts=job.upright_tilts,
        upright_on_grid=job.upright_on_grid,
    )
    timings["describe"] = time.perf_counter() - began
    outcome.poses = search.count
    verdicts: dict[int, tuple[float, str | None, float]] = {}
    for method in job.methods:
        began = time.perf_counter()
        metric, eps_nn, kept = decided_metric(_store(method, job), job)
        timings["sessions"] = timings.get("sessions", 0.0) + time.perf_counter() - began
        began = time.perf_counter()
        placed = search.best(metric, job.demo_X)
        timings["rank"] = timings.get("rank", 0.0) + time.perf_counter() - began
        began = time.perf_counter()
        if placed is None:
            score, shown, tilt, loss = 0.0, None, None, None
        else:
            if placed.index not in verdicts:
                verdicts[placed.index] = verdict(job.relation, reference, obj, placed.pose, tilts)
            score, shown, tilt = verdicts[placed.index]
            loss = placed.loss
        timings["judge"] = timings.get("judge", 0.0) + time.perf_counter() - began
        outcome.placements.append(
            {
                "method": method,
                "score": score,
                "loss": loss,
                "eps_nn": eps_nn,
                "prior_kept": kept,
                "shown": shown,
                "tilt": tilt,
                "pose": None if placed is None else int(placed.index),
            }
        )
    outcome.checked = search.checked
    return outcome
