"""A robot's lifetime in one database: what retraining and the teaching path cost at size.

For each N: generate the synthetic dataset with N base scenes (seeded; no estimate stands
in for anything), store them with an LMNN prior fitted on them, run S simulated teaching
sessions through `TeachingSession` (two demos of a held-out relation each, the oracle
answering every neighbour query by the scene's true relation, decide, finish), then
measure, each in a fresh process where a user would run a command:

* ``teachbot retrain --json``: wall seconds and peak resident memory (``wait4``);
* neighbour retrieval for one demo: the 8 nearest scenes of D under the prior, with the
  store open (as ``teachbot teach`` holds it), through the teaching path's own
  `nearest_queries`; median over 20 demos, and the first call, which also reads D's
  descriptors and maps them through the prior;
* ``teachbot sessions list --json`` and ``teachbot sessions show ID --json``: wall seconds;
* ``teachbot db import`` of another database of min(N, 20,000) generated scenes (another
  seed) into a copy of this one: wall seconds.

Without ``--scenes`` it runs N = 546, 5,000, 20,000, 50,000 (S = N / 25 unless given)
and prints the table and each cost's growth exponent (least squares on log cost against
log N).  The machine may be shared: times are upper bounds.

Run:  python benchmarks/lifelong.py --scenes N [--sessions S] [--out DB] [--json]
Writes benchmarks/results/lifelong.json (the runs of this invocation).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DEFAULT_SIZES = (546, 5000, 20000, 50000)
IMPORT_SCENES = 20000
CHUNK = 2500  # scenes per generator run
WORKERS = 8  # processes generating scenes and running sessions
DEMOS_PER_SESSION = 2
NEIGHBOURS = 8
COSTS = ("retrain_seconds", "retrain_peak_mb", "neighbours_ms", "sessions_list_seconds")
COSTS += ("sessions_show_seconds", "import_seconds", "retrain_cpu_seconds")
COSTS += ("sessions_list_cpu_seconds", "sessions_show_cpu_seconds", "import_cpu_seconds")


def say(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def generate(scenes: int, held_out_per_relation: int, seed: int):
    """(dataset, descriptors) of the synthetic generator at this size."""
    from teachbot.datasets.synthetic import generate_dataset

    dataset = generate_dataset(
        seed=seed, scenes=scenes, held_out_per_relation=held_out_per_relation
    )
    return dataset, np.asarray(dataset.descriptors(), dtype=np.float64)


def _chunk(scenes: int, seed: int):
    dataset, X = generate(scenes, 0, seed)
    return dataset.scenes, X


def chunk_sizes(scenes: int) -> list[int]:
    """N split into generator runs of at most `CHUNK` scenes (each ≥ 6, one per relation)."""
    count = -(-scenes // CHUNK)
    return [scenes // count + (1 if c < scenes % count else 0) for c in range(count)]


def build_database(
    pool: ProcessPoolExecutor, path: Path, scenes: int, seed: int, prior_kind: str | None
) -> dict:
    """A database of ``scenes`` generated base scenes; returns timings.

    The scenes come from generator runs of at most `CHUNK` scenes with seeds derived from
    ``seed``, run in ``pool`` (several processes share the work on a busy machine); every
    scene is generated, none copied.  ``prior_kind`` None stores a Euclidean prior (a
    database only imported from).
    """
    from teachbot.metrics import baseline
    from teachbot.store import Store
    from teachbot.store.building import fit_prior, populate, relation_labels

    start = time.perf_counter()
    sizes = chunk_sizes(scenes)
    parts = list(pool.map(_chunk, sizes, [seed * 1000 + c for c in range(len(sizes))]))
    all_scenes = [scene for part, _ in parts for scene in part]
    for number, scene in enumerate(all_scenes):
        scene.name = f"{scene.name}-{number}"  # unique names across the runs
    X = np.concatenate([x for _, x in parts])
    generated = time.perf_counter() - start
    relations = [s.relation for s in all_scenes]
    start = time.perf_counter()
    prior = (
        baseline("euclidean")
        if prior_kind is None
        else fit_prior(X, relation_labels(relations), kind=prior_kind, seed=seed)
    )
    fitted = time.perf_counter() - start
    with Store.create_empty(path) as store:
        populate(store, all_scenes, X, prior)
    return {"generate_seconds": generated, "prior_fit_seconds": fitted, "runs": len(sizes)}


def simulate_sessions(pool: ProcessPoolExecutor, path: Path, sessions: int, seed: int) -> dict:
    """S oracle sessions on held-out relations, each with its own two demos.

    The sessions run in the pool's processes at once, on the one database (SQLite WAL:
    each answer is its own short transaction, as in ``teachbot teach``).
    """
    from teachbot.datasets.synthetic import HELD_OUT_RELATIONS

    start = time.perf_counter()
    workers = pool._max_workers
    shares = [list(range(w, sessions, workers)) for w in range(workers)]
    results = list(
        pool.map(
            _sessions_worker,
            [path] * workers,
            shares,
            [seed] * workers,
            [len(HELD_OUT_RELATIONS)] * workers,
        )
    )
    decisions = {"prior": 0, "local": 0}
    for r in results:
        for key in decisions:
            decisions[key] += r[key]
    return {"sessions_seconds": time.perf_counter() - start, "decisions": decisions}


def _sessions_worker(path: Path, numbers: list[int], seed: int, relations: int) -> dict:
    from teachbot.datasets.synthetic import BASE_RELATIONS, HELD_OUT_RELATIONS
    from teachbot.store import Store
    from teachbot.teaching import TeachingSession

    decisions = {"prior": 0, "local": 0}
    if not numbers:
        return decisions
    # this worker's demos: its own generator run of held-out scenes
    per_relation = DEMOS_PER_SESSION * max(
        sum(1 for n in numbers if n % relations == r) for r in range(relations)
    )
    dataset, X = generate(len(BASE_RELATIONS), per_relation, seed * 1000 + 500 + numbers[0])
    demos = {r: [] for r in HELD_OUT_RELATIONS}
    for index, scene in enumerate(dataset.scenes):
        if dataset.held_out[index]:
            scene.name = f"{scene.name}-w{numbers[0]}"
            demos[scene.relation].append(index)
    with Store.open(path, create=False) as store:
        for count, number in enumerate(numbers):
            relation = HELD_OUT_RELATIONS[number % relations]
            turn = sum(1 for n in numbers[:count] if n % relations == number % relations)
            chosen = demos[relation][turn * DEMOS_PER_SESSION : (turn + 1) * DEMOS_PER_SESSION]
            session = TeachingSession.start(
                store,
                relation,
                "oracle",
                [dataset.scenes[i] for i in chosen],
                NEIGHBOURS,
                descriptors=X[chosen],
            )
            while (query := session.current) is not None:
                session.answer(store.scene_relations([query.scene_id])[0] == relation)
            decisions["prior" if session.decide().use_prior else "local"] += 1
            session.finish()
            if (count + 1) % 50 == 0:
                say(f"  worker of session {numbers[0]}: {count + 1}/{len(numbers)} sessions")
    return decisions


def top_up_sessions(path: Path, sessions: int, seed: int) -> dict:
    """Run oracle sessions on a kept database until it holds ``sessions`` (an interrupted
    build, or a database grown further); their demos come from seeds no earlier run used."""
    from teachbot.store import Store

    with Store.open(path, create=False) as store:
        existing = len(store.session_ids())
    if sessions <= existing:
        return {}
    say(f"adding {sessions - existing} oracle sessions to the {existing} of {path}")
    with ProcessPoolExecutor(max_workers=WORKERS) as pool:
        simulated = simulate_sessions(pool, path, sessions - existing, seed + existing)
    say(f"  {simulated['sessions_seconds']:.0f} s")
    return simulated


def timed_child(args: list[str], env: dict) -> tuple[float, float, str, float]:
    """(wall s, peak resident MB, stdout, CPU s) of ``python -m teachbot ARGS`` (wait4).

    CPU seconds (user + system) hardly depend on other processes' load; wall seconds do.
    """
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        start = time.perf_counter()
        process = subprocess.Popen(
            [sys.executable, "-m", "teachbot", *args], stdout=out, stderr=err, env=env
        )
        _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - start
        process.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        if process.returncode != 0:
            raise RuntimeError(f"teachbot {' '.join(args)} failed: {err.read().strip()[-2000:]}")
        cpu = usage.ru_utime + usage.ru_stime
        return wall, usage.ru_maxrss / 1024.0, out.read(), cpu


def neighbour_retrieval(path: Path) -> dict:
    """Median ms to find one demo's 8 nearest scenes of D with the store open, as a
    teaching session asks (`teaching_demos.nearest_queries`); the first query, which
    prepares D for the prior, is reported apart."""
    from teachbot.geometry import DEFAULT_LEAF
    from teachbot.store import Store
    from teachbot.teaching_demos import nearest_queries

    with Store.open(path, create=False) as store:
        prior_id = store.prior_metric_id()
        preset = store.metric_info(prior_id).preset
        demo_ids = [r[0] for r in store.query("SELECT id FROM scenes WHERE source = 'session'")]
        demo_ids = demo_ids[:20] or store.scene_ids()[:20]
        demo_X = store.descriptors(demo_ids, preset)
        times = []
        for x in demo_X:
            start = time.perf_counter()
            database = store.scene_ids(in_database=True)
            nearest_queries(store, prior_id, x[None, :], database, NEIGHBOURS, preset, DEFAULT_LEAF)
            times.append(1000.0 * (time.perf_counter() - start))
    return {"neighbours_ms": float(np.median(times[1:] or times)), "neighbours_first_ms": times[0]}


def measure(
    scenes: int,
    sessions: int,
    out: Path | None,
    seed: int,
    keep: Path,
    reuse: bool = False,
    import_from: Path | None = None,
) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="teachbot-lifelong-", dir=keep))
    path = out if out is not None else folder / "lifelong.sqlite"
    # the database imported into a copy of this one: kept beside --out
    other = path.with_name(path.stem + "-import.sqlite") if out is not None else folder / "i.sqlite"
    if import_from is not None:
        other = import_from
    import_scenes = min(scenes, IMPORT_SCENES)
    if reuse:
        if not (path.exists() and other.exists()):
            raise SystemExit(f"--reuse needs {path} and {other} from an earlier run")
        say(f"re-measuring the databases {path} and {other} of an earlier run")
        built, simulated = {}, top_up_sessions(path, sessions, seed)
    else:
        if path.exists() or (other.exists() and import_from is None):
            raise SystemExit(f"{path} or {other} exists; choose another --out (or --reuse)")
        say(f"N = {scenes}: generating {scenes} scenes (and, alongside, {import_scenes} to import)")
        with ProcessPoolExecutor(max_workers=WORKERS) as pool:
            if import_from is None:
                build_database(pool, other, import_scenes, seed + 1, None)
            built = build_database(pool, path, scenes, seed, "lmnn")
            say(f"running {sessions} oracle sessions in {WORKERS} processes")
            simulated = simulate_sessions(pool, path, sessions, seed)
        seconds = built["generate_seconds"], built["prior_fit_seconds"]
        say(f"  built in {seconds[0]:.0f} s + prior {seconds[1]:.0f} s")
        say(f"  {simulated['sessions_seconds']:.0f} s")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}

    from teachbot.store import Store

    with Store.open(path, create=False) as store:
        labels = store.label_counts(store.scene_ids(in_database=True))
        sessions = len(store.session_ids())
        scenes = store.query("SELECT COUNT(*) FROM scenes WHERE session_id IS NULL")[0][0]
        last_session = store.session_ids()[-1] if sessions else None
    say("teachbot retrain --json")
    retrain_seconds, retrain_mb, retrain_out, retrain_cpu = timed_child(
        ["retrain", "--json", "--db", str(path)], env
    )
    report = json.loads(retrain_out)
    say(f"  {retrain_seconds:.1f} s, {retrain_mb:.0f} MB, kept {report['kept']}")
    retrieval = neighbour_retrieval(path)
    list_seconds, _, _, list_cpu = timed_child(
        ["sessions", "list", "--json", "--db", str(path)], env
    )
    show_seconds = show_cpu = float("nan")
    if last_session is not None:
        show_seconds, _, _, show_cpu = timed_child(
            ["sessions", "show", str(last_session), "--json", "--db", str(path)], env
        )
    target = folder / "import-target.sqlite"
    shutil.copyfile(path, target)
    with Store.open(other, create=False) as store:
        import_scenes = store.count("scenes")
    import_seconds, _, import_out, import_cpu = timed_child(
        ["db", "import", str(other), "--db", str(target), "--json"], env
    )
    row = {
        "scenes": scenes,
        "sessions": sessions,
        "labels": labels["grouped_scenes"] + labels["pairs"],
        "label_detail": labels,
        "retrain_seconds": retrain_seconds,
        "retrain_peak_mb": retrain_mb,
        "retrain_cpu_seconds": retrain_cpu,
        "retrain_kept": report["kept"],
        "retrain_knn_success": report["knn_success"],
        **retrieval,
        "sessions_list_seconds": list_seconds,
        "sessions_list_cpu_seconds": list_cpu,
        "sessions_show_seconds": show_seconds,
        "sessions_show_cpu_seconds": show_cpu,
        "import_scenes": import_scenes,
        "import_seconds": import_seconds,
        "import_cpu_seconds": import_cpu,
        "import_report": json.loads(import_out).get("scenes"),
        "build": {**built, **simulated},
    }
    say(json.dumps({k: v for k, v in row.items() if k not in ("label_detail", "build")}))
    if out is None:
        shutil.rmtree(folder, ignore_errors=True)
    return row


def exponents(rows: list[dict]) -> dict:
    """Slope of log cost against log N for each cost (needs two sizes or more)."""
    result = {}
    sizes = np.log([r["scenes"] for r in rows])
    for cost in COSTS:
        values = np.array([r[cost] for r in rows], dtype=float)
        ok = np.isfinite(values) & (values > 0)
        if ok.sum() >= 2 and len(set(sizes[ok])) >= 2:
            result[cost] = float(np.polyfit(sizes[ok], np.log(values[ok]), 1)[0])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, action="append")
    parser.add_argument("--sessions", type=int)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", dest="as_json")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="measure the --out database of an earlier run again (first adding sessions"
        " up to --sessions, if it holds fewer)",
    )
    parser.add_argument(
        "--import-from",
        type=Path,
        metavar="DB",
        help="import this existing database instead of generating one (e.g. the"
        " -import.sqlite an earlier --out run kept)",
    )
    parser.add_argument(
        "--combine",
        type=Path,
        nargs="+",
        metavar="JSON",
        help="no run: the table and exponents of the rows of earlier runs' JSON files",
    )
    args = parser.parse_args()
    if args.combine:
        rows = [row for file in args.combine for row in json.loads(file.read_text())["rows"]]
        report(sorted(rows, key=lambda r: r["scenes"]), "lifelong.json", args.as_json)
        return
    sizes = args.scenes or list(DEFAULT_SIZES)
    if args.out is not None and len(sizes) > 1:
        parser.error("--out keeps one database: give one --scenes")
    if args.reuse and args.out is None:
        parser.error("--reuse needs --out")
    keep = Path(tempfile.gettempdir())
    rows = []
    for n in sizes:
        sessions = args.sessions if args.sessions is not None else n // 25
        rows.append(measure(n, sessions, args.out, args.seed, keep, args.reuse, args.import_from))
    name = "lifelong.json" if len(sizes) > 1 else f"lifelong-{sizes[0]}.json"
    report(rows, name, args.as_json)


def report(rows: list[dict], name: str, as_json: bool) -> None:
    """Write ``rows`` and their growth exponents to benchmarks/results/NAME; print them."""
    result = {
        "rows": rows,
        "exponents": exponents(rows),
        "machine": {"cpus": os.cpu_count(), "load_average": os.getloadavg()},
    }
    results = Path(__file__).parent / "results"
    results.mkdir(exist_ok=True)
    (results / name).write_text(json.dumps(result, indent=2) + "\n")
    if as_json:
        print(json.dumps(result, indent=2))
        return
    header = ["scenes", "sessions", "labels", *COSTS]
    print(" | ".join(header))
    for r in rows:
        print(" | ".join(f"{r[h]:.3g}" if isinstance(r[h], float) else str(r[h]) for h in header))
    print("growth exponents:", json.dumps(result["exponents"]))


if __name__ == "__main__":
    main()
