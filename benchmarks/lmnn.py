"""Our LMNN against metric-learn's on the same training data, with the same k.

Data: the base scenes of the synthetic household dataset (``default_dataset(seed)``); for
each of the first ``--splits`` cross-validation splits, the training scenes with their
relations as class labels (our LMNN gets Y = equality of labels, metric-learn the labels
themselves), k = 3 target neighbours for both.  Each is fitted once per split, from its own
default settings otherwise (metric-learn 0.7.0: init "auto", max_iter 1000, learn_rate
1e-7, regularization 0.5 = our λ = 1).  Reported per split and in total: fit seconds, their
ratio, and the 5-NN success on the split's test scenes (a test scene succeeds when at least
3 of its 5 nearest training scenes share its relation).  One split's test set is 136 scenes,
so one scene is 0.7 points: several splits make the accuracy comparison meaningful.

BLAS is pinned to one thread for both sides (OPENBLAS_NUM_THREADS=1 and threadpoolctl):
on small matrices multi-threaded BLAS is several times slower and swings with the load.
metric-learn 0.7.0 passes ``force_all_finite`` to scikit-learn, which scikit-learn ≥ 1.8
renamed ``ensure_all_finite``; a shim renames it before metric-learn is imported.

Run:  pip install -e '.[bench]' && python benchmarks/lmnn.py [--splits 3] [--seed 0]
Writes benchmarks/results/lmnn.json.  Goal: ours at least as accurate and ≥ 3× faster.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "lmnn.json"
K_TARGETS = 3
K_EVAL = 5


def _rename_force_all_finite(function):
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        if "force_all_finite" in kwargs:
            kwargs["ensure_all_finite"] = kwargs.pop("force_all_finite")
        return function(*args, **kwargs)

    return wrapper


def import_metric_learn():
    """metric_learn, with scikit-learn's validators accepting its old keyword."""
    import sklearn.utils
    import sklearn.utils.validation as validation

    for name in ("check_array", "check_X_y"):
        patched = _rename_force_all_finite(getattr(validation, name))
        setattr(validation, name, patched)
        if hasattr(sklearn.utils, name):
            setattr(sklearn.utils, name, patched)
    import metric_learn

    return metric_learn


def success(distances: np.ndarray, similar: np.ndarray) -> float:
    nearest = np.argsort(distances, axis=1, kind="stable")[:, :K_EVAL]
    hits = np.take_along_axis(similar, nearest, axis=1).sum(axis=1)
    return float(np.mean(hits >= K_EVAL // 2 + 1))


def fit_both(metric_learn, X, labels, train, test, seed):
    """Fit both LMNNs on one split; their fit seconds and 5-NN success (and Euclidean's)."""
    from teachbot.metrics import LMNN
    from teachbot.metrics.baselines import euclidean_distances

    y_train = labels[train]
    Y = (y_train[:, None] == y_train[None, :]).astype(float)
    similar = (labels[test][:, None] == y_train[None, :]).astype(float)
    row = {"euclidean_knn_success": success(euclidean_distances(X[test], X[train]), similar)}

    start = time.perf_counter()
    ours = LMNN(k=K_TARGETS).fit(X[train], Y)
    row["ours_fit_seconds"] = time.perf_counter() - start
    row["ours_knn_success"] = success(ours.pairwise(X[test], X[train]), similar)

    theirs = metric_learn.LMNN(n_neighbors=K_TARGETS, random_state=seed)
    start = time.perf_counter()
    theirs.fit(X[train], y_train)
    row["metric_learn_fit_seconds"] = time.perf_counter() - start
    mapped_train, mapped_test = theirs.transform(X[train]), theirs.transform(X[test])
    row["metric_learn_knn_success"] = success(
        euclidean_distances(mapped_test, mapped_train), similar
    )
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--splits", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from teachbot.datasets import default_dataset
    from teachbot.evaluation.knn import dataset_splits

    base = default_dataset(seed=args.seed).base()
    X = base.descriptors()
    labels = np.array([str(r) for r in base.relations])
    splits = dataset_splits(base)[: args.splits]
    metric_learn = import_metric_learn()

    rows = []
    print(
        f"{'split':>5s} {'ours (s)':>9s} {'m-l (s)':>9s} {'ratio':>6s} "
        f"{'Euclid':>7s} {'ours':>7s} {'m-l':>7s}   (5-NN success %)"
    )
    with threadpool_limits(limits=1):
        for number, (train, test) in enumerate(splits):
            row = fit_both(metric_learn, X, labels, train, test, args.seed)
            rows.append(row)
            print(
                f"{number:5d} {row['ours_fit_seconds']:9.2f} "
                f"{row['metric_learn_fit_seconds']:9.2f} "
                f"{row['metric_learn_fit_seconds'] / row['ours_fit_seconds']:6.1f} "
                f"{100 * row['euclidean_knn_success']:7.2f} {100 * row['ours_knn_success']:7.2f} "
                f"{100 * row['metric_learn_knn_success']:7.2f}",
                flush=True,
            )

    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in rows]))

    ours_seconds = sum(r["ours_fit_seconds"] for r in rows)
    theirs_seconds = sum(r["metric_learn_fit_seconds"] for r in rows)
    summary = {
        "ours_fit_seconds_total": ours_seconds,
        "metric_learn_fit_seconds_total": theirs_seconds,
        "speedup": theirs_seconds / ours_seconds,
        "euclidean_knn_success_mean": mean("euclidean_knn_success"),
        "ours_knn_success_mean": mean("ours_knn_success"),
        "metric_learn_knn_success_mean": mean("metric_learn_knn_success"),
    }
    summary["goal_met"] = bool(
        summary["ours_knn_success_mean"] >= summary["metric_learn_knn_success_mean"]
        and summary["speedup"] >= 3.0
    )
    result = {
        "benchmark": "lmnn",
        "data": f"synthetic household dataset seed {args.seed}: {len(X)} base scenes, "
        f"{X.shape[1]} values, first {len(splits)} splits (75 % train / 25 % test)",
        "k_targets": K_TARGETS,
        "k_eval": K_EVAL,
        "metric_learn_version": metric_learn.__version__,
        "blas_threads": 1,
        "goal": "ours at least as accurate and >= 3x faster",
        "splits": rows,
        "summary": summary,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
    }
    print(
        f"total fit: ours {ours_seconds:.1f} s, metric-learn {theirs_seconds:.1f} s, "
        f"speed-up {summary['speedup']:.1f}×"
    )
    print(
        f"mean 5-NN success: Euclidean {100 * summary['euclidean_knn_success_mean']:.2f} %, "
        f"ours {100 * summary['ours_knn_success_mean']:.2f} %, "
        f"metric-learn {100 * summary['metric_learn_knn_success_mean']:.2f} %"
    )
    print(f"goal met: {summary['goal_met']}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
