"""Wall time of the full default pose-search grid (21 × 21 × 11 translations × 10 rotations).

Cases: the fixture box (reference) and cylinder clouds of ``../shared/reference/`` (with
meshes of the same dimensions for the collision stage), and two household objects, each at
3 cm and 1 cm leaf.  For each case: the time of the grid stage alone (descriptors + loss)
and of the whole search including the collision stage.  Goals: the whole search under
2.5 s at 3 cm and under 2 minutes at 1 cm (the authors' C++ with OpenMP: 17.6 s and about
1,250 s on this machine kind).

Run:  python benchmarks/pose_search.py [--leaf 0.03 --leaf 0.01] [--repeat 3]
Writes benchmarks/results/pose_search.json.

``--relations`` instead runs the six-relation check of the tests (the demos of each base
relation, a new object pair, the default grid or ``--step S``, an LMNN prior) with the
default placement (``placement``: `SearchOptions.placement()`, as `teachbot teach` and
`teachbot imitate` place), the plain search (the paper's), with refinement, with the
support check (alone, with the stability check, with refinement and with the upright
pass), with the demos' tilts matched (with support and stability, with and without the
upright pass); ``--variant NAME`` runs only those, ``--seed N`` on the dataset of seed N
(the default 0 is the one reported; develop on others).  Writes
benchmarks/results/pose_search_relations[_stepS][_seedN].json: which variant realises
more relations.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import trimesh

from teachbot.descriptor import describe
from teachbot.geometry import ObjectModel, Pose, load_model
from teachbot.imitation import DEFAULT_GRID, Grid, SearchOptions, search_pose

ROOT = Path(__file__).resolve().parent
REFERENCE = ROOT.parent.parent / "shared" / "reference"
RESULTS = ROOT / "results" / "pose_search.json"
GOALS = {0.03: 2.5, 0.01: 120.0}
AUTHORS_CPP = {0.03: 17.6, 0.01: 1250.0}


class _Euclidean:
    name = "euclidean"
    block_sizes = None

    def pairwise(self, A, B):
        from scipy.spatial.distance import cdist

        return cdist(A, B)


def _metric():
    try:
        from teachbot.metrics import baseline

        return baseline("euclidean")
    except ImportError:
        return _Euclidean()


def _fixture_model(name: str, leaf: float, mesh: trimesh.Trimesh) -> ObjectModel:
    """A model with the fixture's raw cloud; at ``leaf`` it downsamples to the fixture's cloud."""
    raw = np.loadtxt(REFERENCE / f"{name}_raw.xyz", dtype=np.float32).astype(np.float64)
    model = ObjectModel(name=f"fixture:{name}", mesh=mesh, points=raw)
    expected = np.loadtxt(REFERENCE / f"leaf{leaf:.2f}" / f"{name}_downsampled.xyz")
    assert len(model.downsampled(leaf)) == len(expected), "downsampling differs from the fixture"
    return model


def _fixture_pair(leaf: float) -> tuple[ObjectModel, ObjectModel]:
    box = trimesh.creation.box(extents=(0.20, 0.15, 0.10))
    box.apply_translation([0.0, 0.0, 0.05])  # as box_raw.xyz: z ∈ [0, 0.10]
    cylinder = trimesh.creation.cylinder(radius=0.04, height=0.12, sections=48)  # centred
    return _fixture_model("box", leaf, box), _fixture_model("cylinder", leaf, cylinder)


def _household_pair() -> tuple[ObjectModel, ObjectModel, str] | None:
    try:
        from teachbot.datasets import HOUSEHOLD_OBJECTS
    except ImportError:
        return None
    names = list(HOUSEHOLD_OBJECTS)
    prefer_reference = [n for n in names if "bowl" in n or "box" in n] or names
    reference = prefer_reference[0]
    prefer_object = [n for n in names if n != reference and ("cup" in n or "mug" in n)]
    obj = (prefer_object or [n for n in names if n != reference])[0]
    return load_model(f"builtin:{reference}"), load_model(f"builtin:{obj}"), f"{reference}+{obj}"


def _demo(reference: ObjectModel, obj: ObjectModel, leaf: float) -> np.ndarray:
    """One demo: the object above the reference's top centre (an "on top" scene)."""
    top = reference.bounds[1, 2] - obj.bounds[0, 2] + 0.005
    pose = Pose(np.array([0.0, 0.0, top]))
    return describe(reference.downsampled(leaf), pose.apply(obj.downsampled(leaf)))[None]


def _run_case(
    label: str, reference: ObjectModel, obj: ObjectModel, leaf: float, repeat: int
) -> dict:
    metric = _metric()
    demo = _demo(reference, obj, leaf)
    # Warm-up: loads the compiled kernel and builds the BVHs outside the timing.
    one_pose = Grid(x=(0.0, 0.0), y=(0.0, 0.0), z=(0.0, 0.0))
    search_pose(demo, metric, reference, obj, SearchOptions(leaf=leaf, grid=one_pose, rotations=2))
    grid_times, total_times = [], []
    result = None
    for _ in range(repeat):
        options = SearchOptions(leaf=leaf, grid=DEFAULT_GRID, top=5)
        result = search_pose(demo, metric, reference, obj, options)
        grid_times.append(result.timings["grid"])
        total_times.append(result.seconds)
    assert result is not None
    row = {
        "case": label,
        "leaf": leaf,
        "points": [len(reference.downsampled(leaf)), len(obj.downsampled(leaf))],
        "poses": result.evaluated,
        "grid_seconds": min(grid_times),
        "total_seconds": min(total_times),
        "collision_stage_seconds": min(total_times) - min(grid_times),
        "poses_checked_for_feasibility": result.checked,
        "poses_per_second": result.evaluated / min(grid_times),
        "goal_seconds": GOALS.get(leaf),
        "authors_cpp_seconds": AUTHORS_CPP.get(leaf) if label.startswith("fixture") else None,
        "repeat": repeat,
        "all_total_seconds": total_times,
    }
    print(
        f"{label:28s} leaf {leaf * 100:.0f} cm  {row['points'][0]:5d}×{row['points'][1]:<4d} "
        f"grid only {row['grid_seconds']:7.2f} s   with collision {row['total_seconds']:7.2f} s "
        f"({result.checked} checked)   {row['poses_per_second']:9.0f} poses/s"
        + (f"   goal < {GOALS[leaf]:g} s" if leaf in GOALS else ""),
        flush=True,
    )
    return row


def _placement_changes() -> dict:
    """The fields in which `SearchOptions.placement()` differs from the paper's search."""
    import dataclasses

    placement, paper = SearchOptions.placement(), SearchOptions.paper()
    return {
        f.name: getattr(placement, f.name)
        for f in dataclasses.fields(placement)
        if getattr(placement, f.name) != getattr(paper, f.name)
    }


def run_relations(
    out: Path,
    step: float | None = None,
    variants: list[str] | None = None,
    seed: int = 0,
) -> None:
    from teachbot.datasets import classify_relation, default_dataset
    from teachbot.evaluation.imitation_cases import imitation_cases
    from teachbot.imitation.contact import scene_contact
    from teachbot.metrics import make_metric
    from teachbot.scene import Placement, Scene
    from teachbot.store.building import relation_similarity

    dataset = default_dataset(seed)
    base = [i for i, held in enumerate(dataset.held_out) if not held]
    X = dataset.descriptors()
    lmnn = make_metric("lmnn").fit(
        X[base], relation_similarity([dataset.scenes[i].relation for i in base])
    )
    options_of = {
        "placement": _placement_changes(),  # the default of teach and imitate
        "plain": {},
        "refine": {"refine": True},
        "support": {"require_support": True},
        "support+stable": {"require_support": True, "require_stable": True},
        "refine+support": {"refine": True, "require_support": True},
        "upright+support": {"upright_yaws": 4, "require_support": True},
        "tilt+support+stable": {
            "match_tilt": True,
            "require_support": True,
            "require_stable": True,
        },
        "tilt+upright+support+stable": {
            "match_tilt": True,
            "upright_yaws": 4,
            "require_support": True,
            "require_stable": True,
        },
    }
    if variants:
        unknown = sorted(set(variants) - set(options_of))
        if unknown:
            raise SystemExit(f"unknown variants {unknown} (known: {', '.join(options_of)})")
        options_of = {name: options_of[name] for name in variants}
    grid = None if step is None else Grid(step=step)
    rows = []
    for case in imitation_cases(dataset):
        relation, ref_spec, obj_spec = case.relation, case.reference, case.object
        demos = X[case.demos]
        tilts = [dataset.scenes[i].object_tilt() for i in case.demos]
        contacts = [scene_contact(dataset.scenes[i]) for i in case.demos]
        reference, obj = load_model(ref_spec), load_model(obj_spec)
        for name, changes in options_of.items():
            options = SearchOptions(grid=grid, top=5, **changes)
            result = search_pose(
                demos, lmnn, reference, obj, options, demo_tilts=tilts, demo_contacts=contacts
            )
            best = result.best
            top5 = [
                classify_relation(
                    Scene("r", Placement(ref_spec, Pose()), Placement(obj_spec, c.pose))
                )
                for c in result.poses
            ]
            got = top5[0] if top5 else None  # the best pose's
            rows.append(
                {
                    "relation": relation,
                    "reference": ref_spec,
                    "object": obj_spec,
                    "variant": name,
                    "classified": got,
                    "success": got == relation,
                    "top5": top5,
                    "success_in_top5": relation in top5,
                    "loss": None if best is None else best.loss,
                    "seconds": result.seconds,
                    "evaluated": result.evaluated,
                }
            )
            print(
                f"{relation:16s} {ref_spec:22s} {obj_spec:22s} {name:15s} → {got!s:18s} "
                f"loss {rows[-1]['loss'] or float('nan'):.4f}  {result.seconds:5.2f} s  "
                f"top-5 {top5}",
                flush=True,
            )
    summary = {
        name: {
            "best": sum(r["success"] for r in rows if r["variant"] == name),
            "in_top5": sum(r["success_in_top5"] for r in rows if r["variant"] == name),
        }
        for name in options_of
    }
    print("relations realised (of 6):", summary)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "benchmark": "pose_search_relations",
                "grid_step": step,
                "dataset_seed": seed,
                "summary": summary,
                "rows": rows,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--relations", action="store_true", help="the six-relation check instead")
    parser.add_argument("--leaf", type=float, action="append", help="leaf sizes (m) [0.03, 0.01]")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case; the fastest counts")
    parser.add_argument("--repeat-fine", type=int, default=1, help="runs per case at leaf < 2 cm")
    parser.add_argument(
        "--step", type=float, help="with --relations: grid step (m) [the default grid's 0.02]"
    )
    parser.add_argument(
        "--variant", action="append", help="with --relations: only these variants (repeatable)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="with --relations: the dataset's seed [0]"
    )
    parser.add_argument(
        "--out",
        type=Path,
        help="where the JSON goes [results/pose_search.json; with --relations "
        "results/pose_search_relations[_stepS][_seedN].json]",
    )
    args = parser.parse_args()
    if args.relations:
        name = "pose_search_relations" + ("" if args.step is None else f"_step{args.step:g}")
        name += "" if args.seed == 0 else f"_seed{args.seed}"
        out = args.out or ROOT / "results" / f"{name}.json"
        run_relations(out, args.step, args.variant, args.seed)
        return
    args.out = args.out or RESULTS
    leaves = args.leaf or [0.03, 0.01]
    rows = []
    household = _household_pair()
    if household is None:
        print("teachbot.datasets not available: household case skipped")
    for leaf in leaves:
        repeat = args.repeat if leaf >= 0.02 else args.repeat_fine
        rows.append(_run_case("fixture box+cylinder", *_fixture_pair(leaf), leaf, repeat))
        if household is not None:
            reference, obj, label = household
            rows.append(_run_case(f"household {label}", reference, obj, leaf, repeat))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "benchmark": "pose_search",
        "grid": "21 x 21 x 11 translations x 10 rotations",
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "results": rows,
    }
    args.out.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
