"""Choose the learned metrics' settings on object-disjoint VALIDATION partitions.

The validation data is a dataset generated with another seed (``--validation-seed``, other
scenes and other object instances) split into object-disjoint partitions with a partition
seed of its own; `teachbot eval knn --protocol new-objects` reports on seed 0's dataset and
partitions, which this script never looks at.  Each setting's mean 5-NN success (retrieved
among the held-apart objects' scenes) is printed and written to
``benchmarks/results/NAME.json``.  A candidate's parameters override
`teachbot.metrics.TUNED_PARAMS` (``{}`` is the tuned setting itself; the first rounds ran
before they existed, over the classes' plain defaults).  ``--protocol random`` scores the
same candidates on the validation dataset's own train/test splits, so that the random-split
table is not chosen on its own splits either.

    python benchmarks/knn_new_objects_tuning.py [--partitions 8] [--only lmnn]
    python benchmarks/knn_new_objects_tuning.py --partition-seed 2000 --partitions 15
    python benchmarks/knn_new_objects_tuning.py --protocol random   # seed 1's own splits
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.datasets.synthetic import generate_dataset
from teachbot.evaluation.knn import (
    dataset_splits,
    knn_experiment,
    object_partitions,
    scene_models,
)

#: The last round (issue 13's square-root features), relative to today's `TUNED_PARAMS`:
#: ``{}`` is the chosen setting, ``{"features": "raw", "margin": 1.0}`` (and for GB-LMNN
#: ``"max_depth": 5``) the one before this round; the baselines for comparison.
CANDIDATES: dict[str, list[dict]] = {
    "bhattacharyya": [{}],
    "chi2": [{}],
    "lmnn": [
        {},
        {"features": "raw", "margin": 1.0},
        {"margin": 1.0},
        {"margin": 3.0},
        {"prior_strength": 0.0},
        {"prior_strength": 3.0},
        {"prior_strength": 30.0},
        {"k": 7},
        {"push_weight": 1.0},
    ],
    "chi2-lmnn": [
        {},
        {"prior_strength": 0.3},
        {"push_weight": 0.5},
        {"k": 7},
    ],
    "gb-lmnn": [
        {},
        {"features": "raw", "margin": 1.0, "max_depth": 5},
        {"max_depth": 5},
        {"max_depth": 2},
        {"n_estimators": 100},
        {"n_estimators": 0},
        {"min_samples_leaf": 30},
    ],
}


def validation_data(seed: int, cache: Path | None) -> dict[str, Any]:
    """Descriptors, labels, scene models and the cross-validation splits of dataset ``seed``."""
    if cache is not None and cache.exists():
        saved = np.load(cache)
        split_train, split_test = saved["split_train"], saved["split_test"]
        return {
            "X": saved["X"],
            "Y": saved["Y"],
            "models": [tuple(pair) for pair in saved["models"]],
            "splits": list(zip(split_train, split_test, strict=True)),
        }
    base = generate_dataset(seed=seed).base()
    data = {
        "X": np.asarray(base.descriptors(), dtype=float),
        "Y": base.similarity(),
        "models": scene_models(base),
        "splits": dataset_splits(base),
    }
    if cache is not None:
        np.savez(
            cache,
            X=data["X"],
            Y=data["Y"],
            models=np.array(data["models"]),
            split_train=np.array([train for train, _ in data["splits"]]),
            split_test=np.array([test for _, test in data["splits"]]),
        )
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--validation-seed", type=int, default=1)
    parser.add_argument("--partition-seed", type=int, default=1000)
    parser.add_argument("--partitions", type=int, default=8)
    parser.add_argument(
        "--protocol",
        choices=("new-objects", "random"),
        default="new-objects",
        help="new-objects: object-disjoint partitions; random: the validation dataset's "
        "own 15 train/test splits (Table I's protocol, on another dataset than it reports)",
    )
    parser.add_argument("--only", default=None, help="one kind (lmnn, chi2-lmnn, gb-lmnn)")
    parser.add_argument("--extra", default=None, help="JSON {kind: [params, ...]} to try")
    parser.add_argument("--cache", default=None, help="npz keeping the validation data")
    parser.add_argument("--name", default="knn_new_objects_tuning", help="results file stem")
    args = parser.parse_args()

    start = time.perf_counter()
    data = validation_data(args.validation_seed, Path(args.cache) if args.cache else None)
    X, Y = data["X"], data["Y"]
    if args.protocol == "random":
        splits, retrieve_from = data["splits"], "train"
    else:
        splits = object_partitions(data["models"], args.partitions, seed=args.partition_seed)
        retrieve_from = "test"
    print(f"validation data ready in {time.perf_counter() - start:.0f} s", flush=True)
    euclid = knn_experiment(X, Y, splits, ["euclidean"], retrieve_from=retrieve_from).methods[0]
    print(f"euclidean {100 * euclid.mean:.2f} ± {100 * euclid.std:.2f}", flush=True)
    candidates = json.loads(args.extra) if args.extra else CANDIDATES
    rows = [{"kind": "euclidean", "params": {}, "mean": euclid.mean, "std": euclid.std}]
    for kind, settings in candidates.items():
        if args.only and kind != args.only:
            continue
        for params in settings:
            result = knn_experiment(
                X, Y, splits, [kind], params={kind: params}, retrieve_from=retrieve_from
            ).methods[0]
            seconds = float(np.mean(result.fit_seconds)) if result.fit_seconds else 0.0
            rows.append(
                {
                    "kind": kind,
                    "params": params,
                    "mean": result.mean,
                    "std": result.std,
                    "fit_seconds": seconds,
                }
            )
            print(
                f"{kind:13s} {json.dumps(params):58s} {100 * result.mean:.2f} ± "
                f"{100 * result.std:.2f}  ({100 * (result.mean - euclid.mean):+.2f}; "
                f"fit {seconds:.2f} s)",
                flush=True,
            )
    out = Path(__file__).parent / "results" / f"{args.name}.json"
    out.parent.mkdir(exist_ok=True)
    payload = {
        "validation_seed": args.validation_seed,
        "protocol": args.protocol,
        "partition_seed": args.partition_seed if args.protocol == "new-objects" else None,
        "splits": len(splits),
        "scenes": len(X),
        "rows": rows,
    }
    out.write_text(json.dumps(payload, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
