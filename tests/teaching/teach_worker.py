"""Teach one session from start to finish with oracle answers (the concurrency tests).

usage: python teach_worker.py DB TEACHER DEMO_POSITION PAUSE_SECONDS

Starts a session of relation ``near-TEACHER`` with one demo at DEMO_POSITION on the line of
`standin.make_store` scenes, answers every query as an oracle would (yes when the neighbour
has the relation of the scene nearest the demo), printing ``session ID`` first and
``answered N SECONDS`` after each answer is committed (how long the answer took), then
finishes the session (``finished``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import standin
from standin import block_scene, line_descriptors

from teachbot.store import Store
from teachbot.teaching import TeachingSession


def oracle(store: Store, position: float):
    """yes/no for a scene id: does it have the relation of the scene nearest ``position``?"""
    ids = store.scene_ids()
    relations = dict(zip(ids, store.scene_relations(ids), strict=True))
    positions = dict(zip(ids, store.descriptors(ids)[:, 0], strict=True))
    target = relations[min(ids, key=lambda i: abs(positions[i] - position))]
    return lambda scene_id: relations[scene_id] == target


def main() -> None:
    db, teacher, position, pause = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    standin.install()
    with Store.open(db, create=False) as store:
        is_yes = oracle(store, position)
        session = TeachingSession.start(
            store,
            f"near-{teacher}",
            teacher,
            [block_scene(f"demo-{teacher}", 0.5)],
            8,
            descriptors=line_descriptors([position]),
        )
        print(f"session {session.id}", flush=True)
        while (query := session.current) is not None:
            began = time.perf_counter()
            session.answer(is_yes(query.scene_id))
            print(f"answered {query.index} {time.perf_counter() - began:.3f}", flush=True)
            time.sleep(pause)
        session.finish()
        print("finished", flush=True)


if __name__ == "__main__":
    main()
