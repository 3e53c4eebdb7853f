"""Poses per second of `teachbot.descriptor.describe_poses` on the reference clouds.

Clouds: the fixture box (reference object) and cylinder of ``../shared/reference/`` at 3 cm
leaf (144 × 60 points) and 1 cm leaf (1,286 × 452 points).  Poses: the pose-search grid of
the authors' imitateRelationFast — 21 × 21 × 11 translations (x, y ∈ [−0.20, 0.20] m,
z ∈ [0, 0.20] m, step 0.02 m) × 10 rotations (identity, 90° about x, 8 seeded random
quaternions) = 48,510 poses — all of them at 3 cm, a seeded subset at 1 cm.

Measured in the same run, so that the ratios hold on a noisy shared machine:
* ``kernel``: `describe_poses` (the compiled kernel), best of ``--repeat`` runs;
* ``numpy_batched``: the plain numpy path `_describe_poses_numpy`, batched over poses;
* ``plain_per_pose``: `describe` called once per pose on the moved cloud (one pose at a
  time, the way a straightforward implementation evaluates a grid).
* per CPU-second on one thread (``time.process_time``, numba set to one thread): the same
  kernel and plain rates, a figure that other processes' load hardly changes.
The authors' C++ (OpenMP, 2 threads, this machine kind) is listed for context: 2,750
poses/s at 3 cm and 38 poses/s at 1 cm (``../shared/reference/README.md``).
Goals: ≥ 25,000 poses/s at 3 cm and ≥ 400 poses/s at 1 cm on 2 cores.

Run:  python benchmarks/descriptor.py [--repeat 3] [--fine-poses 2000]
Writes benchmarks/results/descriptor.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from teachbot.descriptor import _describe_poses_numpy, describe, describe_poses

ROOT = Path(__file__).resolve().parent
RESULTS = ROOT / "results" / "descriptor.json"
AUTHORS_CPP = {"leaf0.03": 2750.0, "leaf0.01": 38.0}
GOALS = {"leaf0.03": 25_000.0, "leaf0.01": 400.0}


def reference_dir() -> Path:
    env = os.environ.get("TEACHBOT_REFERENCE_DIR")
    return Path(env) if env else ROOT.parent.parent / "shared" / "reference"


def pose_grid(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(48,510 rotation matrices, 48,510 translations), rotation-major."""
    xy = np.round(np.arange(-0.20, 0.2001, 0.02), 10)
    z = np.round(np.arange(0.0, 0.2001, 0.02), 10)
    translations = np.stack(np.meshgrid(xy, xy, z, indexing="ij"), axis=-1).reshape(-1, 3)
    rotations = np.concatenate(
        [
            np.eye(3)[None],
            Rotation.from_euler("x", 90, degrees=True).as_matrix()[None],
            Rotation.random(8, random_state=seed).as_matrix(),
        ]
    )
    return (
        np.repeat(rotations, len(translations), axis=0),
        np.tile(translations, (len(rotations), 1)),
    )


def best_rate(run, poses: int, repeat: int, clock=time.perf_counter) -> float:
    best = np.inf
    for _ in range(repeat):
        start = clock()
        run()
        best = min(best, clock() - start)
    return poses / best


def single_thread_cpu_rate(run, poses: int, repeat: int) -> float:
    """Poses per CPU-second on one thread: barely affected by other processes' load."""
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return best_rate(run, poses, repeat, clock=time.process_time)
    finally:
        numba.set_num_threads(threads)


def bench_leaf(leaf: str, poses: int | None, plain_poses: int, batched_poses: int, repeat: int):
    folder = reference_dir() / leaf
    box = np.loadtxt(folder / "box_downsampled.xyz", dtype=np.float32).astype(np.float64)
    cylinder = np.loadtxt(folder / "cylinder_downsampled.xyz", dtype=np.float32).astype(np.float64)
    rotations, translations = pose_grid()
    if poses is not None and poses < len(translations):
        pick = np.sort(np.random.default_rng(1).choice(len(translations), poses, replace=False))
        rotations, translations = rotations[pick], translations[pick]
    count = len(translations)
    describe_poses(box, cylinder, rotations[:8], translations[:8])  # load / compile the kernel

    result: dict = {}
    kernel_rate = best_rate(
        lambda: result.setdefault("out", describe_poses(box, cylinder, rotations, translations)),
        count,
        repeat,
    )
    cpu_rate = single_thread_cpu_rate(
        lambda: describe_poses(box, cylinder, rotations, translations), count, repeat
    )
    # The baselines on an evenly spread subset of the same poses.
    sub = np.linspace(0, count - 1, plain_poses).astype(int)
    plain_out = []

    def plain():
        plain_out.clear()
        for i in sub:
            plain_out.append(describe(box, cylinder @ rotations[i].T + translations[i]))

    plain_rate = best_rate(plain, len(sub), 1)
    plain_cpu_rate = best_rate(plain, len(sub), 1, clock=time.process_time)
    batch = np.linspace(0, count - 1, batched_poses).astype(int)
    batched_rate = best_rate(
        lambda: _describe_poses_numpy(box, cylinder, rotations[batch], translations[batch]),
        len(batch),
        1,
    )
    max_diff = float(np.abs(np.asarray(plain_out) - result["out"][sub]).max())
    return {
        "points": [len(box), len(cylinder)],
        "poses": count,
        "kernel_poses_per_s": round(kernel_rate, 1),
        "kernel_seconds": round(count / kernel_rate, 3),
        "kernel_one_thread_poses_per_cpu_s": round(cpu_rate, 1),
        "plain_per_pose_poses_per_cpu_s": round(plain_cpu_rate, 1),
        "kernel_vs_plain_per_cpu_s": round(cpu_rate / plain_cpu_rate, 1),
        "numpy_batched_poses_per_s": round(batched_rate, 1),
        "numpy_batched_poses_measured": len(batch),
        "plain_per_pose_poses_per_s": round(plain_rate, 1),
        "plain_per_pose_poses_measured": len(sub),
        "kernel_vs_plain_per_pose": round(kernel_rate / plain_rate, 1),
        "kernel_vs_numpy_batched": round(kernel_rate / batched_rate, 1),
        "authors_cpp_poses_per_s": AUTHORS_CPP[leaf],
        "kernel_vs_authors_cpp": round(kernel_rate / AUTHORS_CPP[leaf], 1),
        "goal_poses_per_s": GOALS[leaf],
        "goal_met": bool(kernel_rate >= GOALS[leaf]),
        "max_abs_difference_kernel_vs_plain": max_diff,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="kernel runs; the best counts")
    parser.add_argument("--fine-poses", type=int, default=2000, help="grid subset at 1 cm")
    args = parser.parse_args()

    import numba

    cases = {
        "leaf0.03": bench_leaf("leaf0.03", None, 500, 1000, args.repeat),
        "leaf0.01": bench_leaf("leaf0.01", args.fine_poses, 20, 20, args.repeat),
    }
    report = {
        "benchmark": "describe_poses on the reference box × cylinder clouds",
        "machine": {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "numba": numba.__version__,
            "numba_threads": numba.get_num_threads(),
            "numba_threading_layer": numba.threading_layer(),
            "load_average_1min": round(os.getloadavg()[0], 2),
        },
        "implementation": "numba kernel, float64, parallel over poses (prange)",
        "cases": cases,
    }
    for leaf, case in cases.items():
        print(
            f"{leaf} ({case['points'][0]} × {case['points'][1]} points, {case['poses']} poses): "
            f"kernel {case['kernel_poses_per_s']:,.0f} poses/s "
            f"(goal {case['goal_poses_per_s']:,.0f}: {'met' if case['goal_met'] else 'NOT met'}); "
            f"numpy batched {case['numpy_batched_poses_per_s']:,.0f}, "
            f"plain per pose {case['plain_per_pose_poses_per_s']:,.0f} → "
            f"×{case['kernel_vs_plain_per_pose']} vs plain, "
            f"×{case['kernel_vs_authors_cpp']} vs the authors' C++ "
            f"({case['authors_cpp_poses_per_s']:,.0f}); "
            f"max |kernel − plain| {case['max_abs_difference_kernel_vs_plain']:.1e}\n"
            f"    per CPU-second on one thread: kernel "
            f"{case['kernel_one_thread_poses_per_cpu_s']:,.0f}, plain per pose "
            f"{case['plain_per_pose_poses_per_cpu_s']:,.0f} (×{case['kernel_vs_plain_per_cpu_s']})"
        )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {RESULTS} (1-min load average {report['machine']['load_average_1min']})")


if __name__ == "__main__":
    main()
