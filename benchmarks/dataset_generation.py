"""Seconds to generate the default synthetic dataset (546 base + 5 × 30 held-out scenes).

Measured in a fresh process, so model building, surface sampling and mesh analysis are
included, as they are for a first `teachbot dataset generate` or the default database
build.  Reported: wall seconds (best of ``--repeat`` fresh generations after the first,
and the first one), CPU seconds (``time.process_time``, which other processes' load hardly
changes), descriptor seconds, and the scenes per second.
Goal: ≤ 30 s wall for the whole dataset on 2 cores (issue limit: 2 minutes).

Run:  python benchmarks/dataset_generation.py [--repeat 2] [--seed 0]
Writes benchmarks/results/dataset_generation.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    wall0, cpu0 = time.perf_counter(), time.process_time()
    from teachbot.datasets.synthetic import generate_dataset

    dataset = generate_dataset(seed=args.seed)
    first_wall, first_cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    again = []
    for _ in range(args.repeat):
        wall0, cpu0 = time.perf_counter(), time.process_time()
        generate_dataset(seed=args.seed)
        again.append((time.perf_counter() - wall0, time.process_time() - cpu0))
    wall0 = time.perf_counter()
    dataset.descriptors()
    descriptor_seconds = time.perf_counter() - wall0
    best_wall = min(w for w, _ in again) if again else first_wall
    result = {
        "scenes": len(dataset),
        "first_run_wall_seconds": round(first_wall, 2),
        "first_run_cpu_seconds": round(first_cpu, 2),
        "warm_best_wall_seconds": round(best_wall, 2),
        "warm_cpu_seconds": [round(c, 2) for _, c in again],
        "scenes_per_second_warm": round(len(dataset) / best_wall, 1),
        "descriptor_seconds": round(descriptor_seconds, 2),
        "goal_wall_seconds": 30,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_average": os.getloadavg(),
        },
    }
    print(json.dumps(result, indent=2))
    out = Path(__file__).parent / "results" / "dataset_generation.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
