"""Answer a stored session's queries from another process (for the kill and concurrency tests).

usage: python answer_worker.py DB SESSION_ID COUNT PAUSE_SECONDS [hold]

Answers COUNT queries (yes for even positions, no for odd), printing ``answered N`` after each
answer is committed, pausing between answers; with ``hold`` it then sleeps until killed.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import standin

from teachbot.store import Store
from teachbot.teaching import TeachingSession


def main() -> None:
    db, session_id, count, pause = (
        sys.argv[1],
        int(sys.argv[2]),
        int(sys.argv[3]),
        float(sys.argv[4]),
    )
    standin.install()
    with Store.open(db, create=False) as store:
        session = TeachingSession.resume(store, session_id)
        for _ in range(count):
            query = session.current
            if query is None:
                break
            session.answer(query.index % 2 == 0)
            print(f"answered {query.index}", flush=True)
            time.sleep(pause)
        print("done", flush=True)
        if len(sys.argv) > 5 and sys.argv[5] == "hold":
            time.sleep(3600)


if __name__ == "__main__":
    main()
