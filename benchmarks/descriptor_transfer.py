"""How much of a held-out relation carries over to new objects through a descriptor?

`teachbot eval generalize` ranks, for each held-out relation, 75 candidate scenes between
two *new* objects by their distance to the demos (scenes of other objects).  This script
asks what the descriptor itself lets carry over, apart from what a teaching session learns,
by giving learners labels a session never gets:

* ``other_objects``: trained on the base scenes (what the prior learns from) and on all
  held-out scenes of the five relations (30 each, the demos' objects), each with its
  relation, then ranking the 75 candidates, which they never saw: a standardised logistic
  regression and a random forest of 300 trees (the relation against everything else, the
  other four held-out relations being exactly the candidates' wrong ones), and the metric
  of `eval generalize`'s kind LMNN fitted on those labels and ranking as the experiment
  does (distance to the nearest of the relation's 30 scenes; Euclidean beside it).  A
  session has the prior, its demos and the neighbours it was answered on: no labelled
  scene of the other held-out relations.
* ``same_objects``: leave-one-out over the 75 candidates themselves (logistic), each scored
  by a classifier trained on the other 74 with their labels: whether the descriptor tells
  the relation apart *between these two objects*.

None of these is a bound (another learner might do better, and a session's local metric,
which only tells one relation from its neighbours, sometimes does); they show how much of
the relation the descriptor shares between objects.  Average precision per relation and the
mean over the five, per descriptor preset, printed and written to
``benchmarks/results/descriptor_transfer[_seedN].json``.

Run:  python benchmarks/descriptor_transfer.py [--seed N] [--preset NAME ...]
(seed 0, the three presets: about 50 s on 2 cores once the dataset is cached.)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import average_precision_score
from sklearn.model_selection import LeaveOneOut, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from teachbot.datasets import default_dataset
from teachbot.evaluation.generalize import RelationTask, build_tasks
from teachbot.evaluation.generalize_result import average_precision, candidate_losses
from teachbot.metrics import make_metric
from teachbot.store.building import relation_similarity

ROOT = Path(__file__).resolve().parent
PRESETS = ("iros2017", "iros2017-oriented", "iros2017-extended")
MAX_SEED = 10_000
LEARNERS = ("logistic", "forest", "lmnn", "euclidean")


def _line(scores: dict[str, float]) -> str:
    return " ".join(f"{name} {scores[name]:.3f}" for name in LEARNERS)


def _classifiers() -> dict:
    return {
        "logistic": make_pipeline(
            StandardScaler(), LogisticRegression(C=1.0, max_iter=5000, class_weight="balanced")
        ),
        "forest": RandomForestClassifier(
            n_estimators=300, class_weight="balanced", random_state=0, n_jobs=2
        ),
    }


def other_objects(
    tasks: list[RelationTask], base_X: np.ndarray, base_relations: list[str]
) -> dict[str, dict[str, float]]:
    """Average precision on each task's candidates of learners given the base scenes and
    every task's held-out scenes, each with its relation."""
    X = np.concatenate([base_X, *(task.descriptors for task in tasks)])
    relation = np.array(
        base_relations + [task.relation for task in tasks for _ in task.descriptors]
    )
    Y = relation_similarity(list(relation))
    metrics = {name: make_metric(name).fit(X, Y) for name in ("lmnn", "euclidean")}
    scores: dict[str, dict[str, float]] = {}
    for task in tasks:
        y = (relation == task.relation).astype(int)
        row = {}
        for name, model in _classifiers().items():
            p = model.fit(X, y).predict_proba(task.candidate_descriptors)[:, 1]
            row[name] = float(average_precision_score(task.correct, p))
        for name, metric in metrics.items():
            losses = candidate_losses(task.descriptors, metric, task.candidate_descriptors, "min")
            row[name] = average_precision(losses, task.correct)
        scores[task.relation] = row
    return scores


def same_objects(tasks: list[RelationTask]) -> dict[str, float]:
    """Leave-one-out average precision over each task's own candidates (logistic)."""
    scores = {}
    for task in tasks:
        y = task.correct.astype(int)
        p = cross_val_predict(
            _classifiers()["logistic"],
            task.candidate_descriptors,
            y,
            cv=LeaveOneOut(),
            method="predict_proba",
        )[:, 1]
        scores[task.relation] = float(average_precision_score(y, p))
    return scores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (0: the reported one)")
    parser.add_argument(
        "--preset", action="append", choices=PRESETS, help="descriptor preset (repeatable)"
    )
    args = parser.parse_args()
    if not 0 <= args.seed <= MAX_SEED:
        parser.error(f"--seed must be in 0..{MAX_SEED}")
    dataset = default_dataset(seed=args.seed)
    base = dataset.base()
    base_relations = [scene.relation for scene in base.scenes]
    results = []
    for preset in args.preset or PRESETS:
        started = time.perf_counter()
        tasks = build_tasks(dataset, preset=preset, seed=args.seed)
        base_X = np.asarray(base.descriptors(preset=preset), dtype=float)
        other, same = other_objects(tasks, base_X, base_relations), same_objects(tasks)
        row = {
            "preset": preset,
            "other_objects": other,
            "same_objects": same,
            "mean": {
                **{
                    f"other_objects_{name}": float(np.mean([s[name] for s in other.values()]))
                    for name in LEARNERS
                },
                "same_objects_logistic": float(np.mean(list(same.values()))),
            },
            "seconds": round(time.perf_counter() - started, 1),
        }
        results.append(row)
        mean = row["mean"]
        print(
            f"{preset} ({row['seconds']} s), other objects: "
            + _line({name: mean[f"other_objects_{name}"] for name in LEARNERS})
            + f"; same objects: logistic {mean['same_objects_logistic']:.3f}"
        )
        for relation, scores in other.items():
            print(f"   {relation:20s} {_line(scores)}; same objects {same[relation]:.3f}")
    name = "descriptor_transfer" + (f"_seed{args.seed}" if args.seed else "")
    out = ROOT / "results" / f"{name}.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps({"seed": args.seed, "presets": results}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
