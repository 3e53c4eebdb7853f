"""Placements of `teachbot teach` on the built-in demo sets, with an oracle teacher.

For each built-in demo set (a held-out relation of the default dataset): a teaching session
on a copy of the database, every neighbour query answered by the oracle (yes when the
neighbour shows the demos' relation), the decision, and the placement of the two new
objects the app suggests, searched as `teachbot teach` does (the demos' tilts, settled, at
rest) and with `--paper-search` (the paper's search alone).  The placed pose is judged with
the dataset's relation checks.  Prints and writes for each set and search: the relation
the placement shows, its loss, the poses evaluated and the wall time of the search.

Run:  python benchmarks/teach_placement.py [--db PATH] [--seed N]
Writes benchmarks/results/teach_placement.json.  The database is copied (built first into
a temporary folder when PATH does not exist), so no session is added to it.  ``--seed N``
(N ≠ 0) builds the built-in database from the dataset of seed N instead (to develop on).
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
RESULTS = ROOT / "results" / "teach_placement.json"


def run(db: Path, out: Path, seed: int = 0) -> None:
    from teachbot.cli.teach import open_store_with_progress
    from teachbot.datasets import classify_relation
    from teachbot.imitation import SearchOptions
    from teachbot.tui.backend import TeachBackend, stored_demo_sets

    searches = {"teach": SearchOptions.placement(), "paper-search": SearchOptions.paper()}
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / "teachbot.sqlite"
        if seed != 0:
            from teachbot.store.building import build_default_database

            print(f"building the built-in database of dataset seed {seed} …", flush=True)
            build_default_database(copy, seed=seed)
        elif db.exists():
            shutil.copy(db, copy)
        store = open_store_with_progress(copy)
        try:
            # The demo sets of the database's own dataset seed (asked for with another
            # seed, the store would replace them by that seed's).
            backend = TeachBackend(store, demo_sets=lambda: stored_demo_sets(store, seed))
            for demo_set in backend.demo_sets():
                for name, options in searches.items():
                    session = backend.start_session(
                        demo_set.relation, "oracle", list(demo_set.scenes), 8
                    )
                    while (query := session.current) is not None:
                        session.answer(query.scene.relation == demo_set.relation)
                    decision = session.decide()
                    reference, obj = backend.default_new_objects(session)
                    began = time.perf_counter()
                    placed = backend.place(session, reference, obj, options)
                    seconds = time.perf_counter() - began
                    shown = classify_relation(placed.scene) if placed.scene else None
                    best = placed.search.best
                    rows.append(
                        {
                            "relation": demo_set.relation,
                            "search": name,
                            "reference": reference,
                            "object": obj,
                            "eps_nn": decision.eps_nn,
                            "decision": "prior" if decision.use_prior else "local",
                            "shows": shown,
                            "success": shown == demo_set.relation,
                            "loss": None if best is None else best.loss,
                            "evaluated": placed.search.evaluated,
                            "seconds": seconds,
                        }
                    )
                    r = rows[-1]
                    print(
                        f"{r['relation']:20s} {name:13s} {reference:22s} {obj:22s} "
                        f"→ {shown!s:20s} {r['evaluated']:7d} poses {seconds:6.2f} s",
                        flush=True,
                    )
        finally:
            store.close()
    summary = {name: sum(r["success"] for r in rows if r["search"] == name) for name in searches}
    print(f"relations shown by the placement (of {len(rows) // len(searches)}):", summary)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "benchmark": "teach_placement",
                "machine": platform.platform(),
                "dataset_seed": seed,
                "rows": rows,
                "summary": summary,
            },
            indent=2,
        )
    )
    print(f"wrote {out}")


def main() -> None:
    from teachbot.cli.common import default_db_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", type=Path, default=None, help="database [the default one]")
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="dataset seed of the database: 0 copies --db, another builds one [0]",
    )
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    out = (
        args.out if args.seed == 0 else args.out.with_name(f"{args.out.stem}_seed{args.seed}.json")
    )
    run(args.db or default_db_path(), out, args.seed)


if __name__ == "__main__":
    main()
