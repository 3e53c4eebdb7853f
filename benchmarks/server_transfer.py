"""Moving a large SQLite knowledge base onto a PostgreSQL server and back, with digests.

Builds an SQLite file with ``--scenes`` scenes (default 20,000), then times
``teachbot db import FILE --db URL`` into an empty server database (a verbatim copy) and
``teachbot db export OUT --db URL`` back into a new file, each in a fresh process, and
compares the content digests (`teachbot.store.copying.content_digest`: every table's rows
in key order) of the file, the server database and the exported file.

How the file is made (``teachbot dataset generate`` would take far too long for 20,000
scenes: it builds and describes each scene's geometry): scenes of built-in models at
seeded random poses with one of six relation names, stored through `Store.add_scene`;
their descriptors are seeded random 39-bin histograms (normalised like real ones), stored
through `Store.put_descriptors` — the copy moves bytes and is indifferent to what they
describe.  Dataset labels: each scene against ``--partners`` random others (y = same
relation name).  A Euclidean prior.  Then ``--sessions`` real teaching sessions through
`TeachingSession` (kNN of the prior over all scenes, oracle answers, decided and finished;
the last one left unfinished), so queries, the answer log, teacher and implied labels and
local metrics are in the file too.

Run:  python benchmarks/server_transfer.py --url postgresql://postgres@127.0.0.1:55432/postgres
      [--scenes 20000] [--partners 10] [--sessions 12] [--seed 0]
The URL's database is used only to create (and at the end drop) a database of its own.
Writes benchmarks/results/server_transfer.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

import numpy as np

RELATIONS = ("on top", "on top, corner", "inside", "inside, inclined", "next to", "inclined")
MODELS = ("builtin:box", "builtin:cylinder", "builtin:open_cup", "builtin:bowl")


def build_file(path: Path, scenes: int, partners: int, sessions: int, seed: int) -> dict:
    """The SQLite knowledge base described in the module notes."""
    from teachbot.geometry import Pose
    from teachbot.metrics import baseline
    from teachbot.scene import Placement, Scene
    from teachbot.store import Store
    from teachbot.teaching import TeachingSession

    rng = np.random.default_rng(seed)
    relation_of = rng.integers(len(RELATIONS), size=scenes)

    def scene(name: str, relation: int) -> Scene:
        reference, moving = rng.choice(MODELS, size=2)
        at = np.round(rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.2]), 4)
        return Scene(
            name,
            Placement(str(reference)),
            Placement(str(moving), Pose(at)),
            relation=RELATIONS[relation],
            source="benchmark",
        )

    X = rng.dirichlet(np.ones(18), size=(scenes, 2))
    X = np.concatenate([X[:, 0], X[:, 1], rng.dirichlet(np.ones(3), size=scenes)], axis=1) / 3
    began = time.perf_counter()
    with Store.create_empty(path) as store:
        with store.transaction():
            ids = [store.add_scene(scene(f"scene-{i}", r)) for i, r in enumerate(relation_of)]
            store.put_descriptors(ids, X)
            a = np.repeat(np.arange(scenes), partners)
            b = rng.integers(scenes, size=a.size)
            keep = a != b
            a, b = a[keep], b[keep]
            y = (relation_of[a] == relation_of[b]).astype(int)
            ids_array = np.asarray(ids)
            store.add_labels(
                zip(ids_array[a].tolist(), ids_array[b].tolist(), y.tolist(), strict=True),
                "dataset",
            )
            prior = baseline("euclidean").fit(X[:100], np.eye(100))
            store.add_metric(prior, prior=True, note="benchmark prior")
        for s in range(sessions):
            relation = int(rng.integers(len(RELATIONS)))
            demos = [scene(f"demo-{s}-{d}", relation) for d in range(2)]
            session = TeachingSession.start(
                store,
                f"taught-{s}",
                f"teacher-{s % 3}",
                demos,
                8,
                descriptors=X[rng.integers(scenes, size=2)],
            )
            relations = dict(zip(ids, (RELATIONS[r] for r in relation_of), strict=True))
            while (query := session.current) is not None:
                session.answer(relations[query.scene_id] == RELATIONS[relation])
            if s < sessions - 1:
                session.finish()
        counts = {t: store.count(t) for t in ("scenes", "labels", "sessions", "metrics")}
    return {**counts, "build_seconds": round(time.perf_counter() - began, 1)}


def teachbot(*args: str) -> float:
    """Run ``teachbot ARGS`` in a fresh process; its wall seconds."""
    began = time.perf_counter()
    subprocess.run([sys.executable, "-m", "teachbot", *args], check=True, stdout=subprocess.PIPE)
    return time.perf_counter() - began


def digest(location) -> str:
    from teachbot.store import Store
    from teachbot.store.copying import content_digest

    with Store.open(location, create=False) as store:
        return content_digest(store)["sha256"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default=os.environ.get("TEACHBOT_TEST_PG"), required=False)
    parser.add_argument("--scenes", type=int, default=20_000)
    parser.add_argument("--partners", type=int, default=10)
    parser.add_argument("--sessions", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if not args.url:
        parser.error("give --url postgresql://USER@HOST:PORT/DB (or set TEACHBOT_TEST_PG)")
    import psycopg

    from teachbot.store.location import ServerLocation

    database = f"teachbot_bench_{uuid.uuid4().hex[:8]}"
    parts = urlsplit(args.url)
    server = ServerLocation(urlunsplit(parts._replace(path=f"/{database}")))
    with psycopg.connect(args.url, autocommit=True) as admin:
        admin.execute(f'CREATE DATABASE "{database}"')
    try:
        with tempfile.TemporaryDirectory(prefix="teachbot-bench-") as folder:
            source, back = Path(folder) / "robot.sqlite", Path(folder) / "back.sqlite"
            built = build_file(source, args.scenes, args.partners, args.sessions, args.seed)
            print(f"built {source}: {built}", file=sys.stderr)
            import_seconds = teachbot("db", "import", str(source), "--db", server.url)
            export_seconds = teachbot("db", "export", str(back), "--db", server.url)
            digests = {"file": digest(source), "server": digest(server), "export": digest(back)}
            sizes = {"file_bytes": source.stat().st_size, "export_bytes": back.stat().st_size}
    finally:
        with psycopg.connect(args.url, autocommit=True) as admin:
            admin.execute(f'DROP DATABASE IF EXISTS "{database}" WITH (FORCE)')
    result = {
        "file": {**built, **sizes},
        "db_import_seconds": round(import_seconds, 2),
        "db_export_seconds": round(export_seconds, 2),
        "digests": digests,
        "digests_equal": len(set(digests.values())) == 1,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_average": os.getloadavg(),
            "note": "the PostgreSQL server runs on the same machine",
        },
    }
    print(json.dumps(result, indent=2))
    out = Path(__file__).parent / "results" / "server_transfer.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
