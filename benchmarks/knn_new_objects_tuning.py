"""Choose the learned metrics' settings on object-disjoint VALIDATION partitions.

The validation data is a dataset generated with another seed (``--validation-seed``, other
scenes and other object instances) split into object-disjoint partitions with a partition
seed of its own; `teachbot eval knn --protocol new-objects` reports on seed 0's dataset and
partitions, which this script never looks at.  Each setting's mean 5-NN success (retrieved
among the held-apart objects' scenes) is printed and written to
``benchmarks/results/NAME.json``.  A candidate's parameters override
`teachbot.metrics.TUNED_PARAMS` (``{}`` is the tuned setting itself; the rounds that chose
those settings ran before they existed, over the classes' plain defaults).

    python benchmarks/knn_new_objects_tuning.py [--partitions 8] [--only lmnn]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from teachbot.datasets.synthetic import generate_dataset
from teachbot.evaluation.knn import knn_experiment, object_partitions, scene_models

CANDIDATES: dict[str, list[dict]] = {
    "lmnn": [
        {},
        {"prior_strength": 0.1},
        {"prior_strength": 0.3},
        {"prior_strength": 1.0},
        {"prior_strength": 3.0},
        {"k": 5},
        {"k": 5, "prior_strength": 0.3},
        {"k": 5, "prior_strength": 1.0},
        {"margin": 0.5, "prior_strength": 0.3},
        {"margin": 2.0, "prior_strength": 0.3},
        {"push_weight": 0.5, "prior_strength": 0.3},
        {"max_outer": 2, "max_iter": 30},
    ],
    "chi2-lmnn": [
        {},
        {"prior_strength": 0.3},
        {"prior_strength": 1.0},
        {"k": 5},
        {"k": 5, "prior_strength": 0.3},
    ],
    "gb-lmnn": [
        {},
        {"n_estimators": 20},
        {"n_estimators": 20, "max_depth": 3},
        {"n_estimators": 50, "max_depth": 3, "min_samples_leaf": 30},
        {"n_estimators": 20, "learning_rate": 0.02},
        {"n_estimators": 0},
    ],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--validation-seed", type=int, default=1)
    parser.add_argument("--partition-seed", type=int, default=1000)
    parser.add_argument("--partitions", type=int, default=8)
    parser.add_argument("--only", default=None, help="one kind (lmnn, chi2-lmnn, gb-lmnn)")
    parser.add_argument("--extra", default=None, help="JSON {kind: [params, ...]} to try")
    parser.add_argument("--cache", default=None, help="npz keeping the validation data")
    parser.add_argument("--name", default="knn_new_objects_tuning", help="results file stem")
    args = parser.parse_args()

    start = time.perf_counter()
    cache = Path(args.cache) if args.cache else None
    if cache is not None and cache.exists():
        saved = np.load(cache)
        X, Y, models = saved["X"], saved["Y"], [tuple(pair) for pair in saved["models"]]
    else:
        dataset = generate_dataset(seed=args.validation_seed)
        base = dataset.base()
        X = np.asarray(base.descriptors(), dtype=float)
        Y = base.similarity()
        models = scene_models(base)
        if cache is not None:
            np.savez(cache, X=X, Y=Y, models=np.array(models))
    partitions = object_partitions(models, args.partitions, seed=args.partition_seed)
    print(f"validation data ready in {time.perf_counter() - start:.0f} s", flush=True)
    euclid = knn_experiment(X, Y, partitions, ["euclidean"], retrieve_from="test").methods[0]
    print(f"euclidean {100 * euclid.mean:.2f} ± {100 * euclid.std:.2f}", flush=True)
    candidates = json.loads(args.extra) if args.extra else CANDIDATES
    rows = [{"kind": "euclidean", "params": {}, "mean": euclid.mean, "std": euclid.std}]
    for kind, settings in candidates.items():
        if args.only and kind != args.only:
            continue
        for params in settings:
            result = knn_experiment(
                X, Y, partitions, [kind], params={kind: params}, retrieve_from="test"
            ).methods[0]
            rows.append({"kind": kind, "params": params, "mean": result.mean, "std": result.std})
            seconds = float(np.mean(result.fit_seconds))
            print(
                f"{kind:10s} {json.dumps(params):60s} {100 * result.mean:.2f} ± "
                f"{100 * result.std:.2f}  (+{100 * (result.mean - euclid.mean):.2f}; "
                f"fit {seconds:.2f} s)",
                flush=True,
            )
    out = Path(__file__).parent / "results" / f"{args.name}.json"
    out.parent.mkdir(exist_ok=True)
    payload = {
        "validation_seed": args.validation_seed,
        "partition_seed": args.partition_seed,
        "partitions": args.partitions,
        "scenes": len(X),
        "rows": rows,
    }
    out.write_text(json.dumps(payload, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
