"""Three teachers teach into one knowledge base at once; one is SIGKILLed and resumes.

On both back ends: an SQLite file and a PostgreSQL server database (DESIGN.md §8: every
answer committed as given, a killed client loses nothing, sessions of different teachers
do not block each other for more than a moment).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from standin import make_store
from teach_worker import oracle

from teachbot.store import Store
from teachbot.teaching import TeachingSession

WORKER = Path(__file__).with_name("teach_worker.py")
TEACHERS = {"ada": 5.2, "bo": 20.3, "cy": 11.6}  # demo positions on the 0..29 line
KILLED = "bo"


def start_worker(location, teacher: str, pause: float) -> subprocess.Popen:
    args = [sys.executable, str(WORKER), str(location), teacher, str(TEACHERS[teacher]), str(pause)]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def read_line(process: subprocess.Popen) -> str:
    line = process.stdout.readline()
    assert line, process.stderr.read()
    return line.strip()


def test_three_teachers_at_once_one_killed_resumes(db_location):
    store, _ = make_store(db_location, np.arange(30.0), ["a"] * 15 + ["b"] * 15)
    with store:  # the oracles know the base scenes only
        oracles = {name: oracle(store, position) for name, position in TEACHERS.items()}
    began = time.perf_counter()
    # The one to be killed pauses longer, so that it is still mid-session when the kill
    # lands however slowly this process reads its lines.
    pauses = {name: 1.0 if name == KILLED else 0.05 for name in TEACHERS}
    workers = {name: start_worker(db_location, name, pauses[name]) for name in TEACHERS}
    session_ids = {name: int(read_line(p).split()[1]) for name, p in workers.items()}

    seen = []
    while len(seen) < 3:  # the killed teacher is mid-session, the others answering too
        seen.append(int(read_line(workers[KILLED]).split()[1]))
    os.kill(workers[KILLED].pid, signal.SIGKILL)
    workers[KILLED].wait(timeout=30)
    assert workers[KILLED].returncode == -signal.SIGKILL

    answer_seconds = []
    for name, process in workers.items():
        if name == KILLED:
            continue
        out = process.stdout.read()  # (what readline has buffered too, unlike communicate)
        process.wait(timeout=120)
        assert process.returncode == 0, process.stderr.read()
        assert out.splitlines()[-1] == "finished"
        answer_seconds += [float(line.split()[2]) for line in out.splitlines()[:-1]]
    elapsed = time.perf_counter() - began
    # Each answer is committed in its own short transaction while the other teachers answer
    # too: none waits on another session for more than a moment (generous bounds, for a
    # loaded 2-core machine; start-up of three Pythons included in the total).
    assert len(answer_seconds) == 16 and max(answer_seconds) < 5, answer_seconds
    assert elapsed < 60, elapsed

    with Store.open(db_location, create=False) as store:
        for name, session_id in session_ids.items():
            session = TeachingSession.resume(store, session_id)
            assert session.teacher == name and session.relation == f"near-{name}"
            is_yes = oracles[name]
            answered = [q for q in session.queries if q.answer is not None]
            assert [q.index for q in answered] == list(range(len(answered)))  # no gaps
            for q in answered:  # every committed answer is there, as given, with its label
                assert q.answer is is_yes(q.scene_id)
                a, b = sorted((session.demo_ids[0], q.scene_id))
                rows = store.query(
                    "SELECT y FROM labels WHERE scene_a = ? AND scene_b = ? AND source = 'teacher'"
                    " AND session_id = ?",
                    (a, b, session_id),
                )
                assert rows == [(int(q.answer),)]
            if name != KILLED:
                assert session.state == "finished" and len(answered) == 8
                continue
            assert session.state == "asking" and len(answered) >= len(seen)
            assert session.current.index == len(answered)  # resumes at the next unanswered
            while (query := session.current) is not None:
                session.answer(is_yes(query.scene_id))
            session.finish()
        states = {TeachingSession.resume(store, i).state for i in session_ids.values()}
        assert states == {"finished"}
        assert len(store.session_ids()) == 3
