"""How fast `esc` stops a placement search of `teachbot teach` (issue: within 0.5 s).

A teaching session on the built-in ``upside_down_on_top`` demos (oracle answers), then the
placement search as `teachbot teach` runs it (the demos' tilts, settled, at rest), cancelled
from another thread at given moments: while describing the grid and during the feasibility
walk (settling and stability checks).  Measures the time from setting the cancel event to
the search thread returning (the app itself gives the screen back at once on esc and shows
the search's best pose so far when the thread returns).  Also prints how long each phase
ran without a cancel.

Run:  python benchmarks/teach_cancel.py [--db PATH]
Writes benchmarks/results/teach_cancel.json.  The database is copied, so no session is added.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
RESULTS = ROOT / "results" / "teach_cancel.json"
RELATION = "upside_down_on_top"


def _session(backend):
    demo_set = next(s for s in backend.demo_sets() if s.relation == RELATION)
    session = backend.start_session(RELATION, "oracle", list(demo_set.scenes), 8)
    while (query := session.current) is not None:
        session.answer(query.scene.relation == RELATION)
    session.decide()
    return session


def _search(backend, session, options, cancel_in_phase: str | None, delay: float) -> dict:
    from teachbot.imitation import SearchOptions

    reference, obj = backend.default_new_objects(session)
    cancel = threading.Event()
    phases: dict[str, float] = {}
    began = time.perf_counter()
    state: dict[str, float] = {}

    def stage(s) -> None:
        now = time.perf_counter()
        phases.setdefault(s.phase, now - began)
        if cancel_in_phase == s.phase and "armed" not in state:
            state["armed"] = now

    def watchdog() -> None:
        while not cancel.is_set():
            armed = state.get("armed")
            if armed is not None and time.perf_counter() - armed >= delay:
                state["set"] = time.perf_counter()
                cancel.set()
                return
            time.sleep(0.005)

    guard = threading.Thread(target=watchdog, daemon=True)
    if cancel_in_phase is not None:
        guard.start()
    placed = backend.place(
        session, reference, obj, SearchOptions.placement(**options), cancel=cancel, stage=stage
    )
    ended = time.perf_counter()
    cancel.set()
    return {
        "cancel_in": cancel_in_phase,
        "after_seconds": delay,
        "cancelled": placed.search.cancelled,
        "latency_seconds": (ended - state["set"]) if "set" in state else None,
        "search_seconds": ended - began,
        "phase_starts": phases,
        "reference": reference,
        "object": obj,
    }


def run(db: Path, out: Path) -> None:
    from teachbot.cli.teach import open_store_with_progress
    from teachbot.tui.backend import TeachBackend

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / "teachbot.sqlite"
        if db.exists():
            shutil.copy(db, copy)
        store = open_store_with_progress(copy)
        try:
            backend = TeachBackend(store)
            session = _session(backend)
            for phase, delay in [(None, 0.0), ("grid", 0.3), ("feasible", 1.0), ("feasible", 4.0)]:
                row = _search(backend, session, {}, phase, delay)
                rows.append(row)
                latency = row["latency_seconds"]
                print(
                    f"cancel in {phase or '—':9} after {delay:3.1f} s: "
                    + (f"stopped {latency:.3f} s after esc" if latency is not None else "no cancel")
                    + f"  (search {row['search_seconds']:.1f} s, phases {row['phase_starts']})"
                )
        finally:
            store.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    report = {"machine": platform.platform(), "relation": RELATION, "runs": rows}
    out.write_text(json.dumps(report, indent=2))
    print(f"wrote {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", type=Path, default=Path("sessions/teachbot.sqlite"))
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    run(args.db, args.out)


if __name__ == "__main__":
    main()
