"""A session killed with SIGKILL loses no answer; a reader and a writer work at once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from standin import block_scene, line_descriptors, make_store, run_main

from teachbot.store import Store
from teachbot.teaching import TeachingSession

WORKER = Path(__file__).with_name("answer_worker.py")


@pytest.fixture
def session_db(db_location):
    """A database with one session of 2 demos × Q = 8 (12 distinct neighbours), asking."""
    path = db_location
    store, _ = make_store(path, np.arange(30.0), ["a"] * 15 + ["b"] * 15)
    with store:
        demos = [block_scene("d0"), block_scene("d1")]
        session = TeachingSession.start(
            store, "new", "ada", demos, 8, descriptors=line_descriptors([5.2, 9.2])
        )
        assert len(session.queries) == 12
        return path, session.id


def worker(path, session_id, count, pause, hold=False):
    args = [sys.executable, str(WORKER), str(path), str(session_id), str(count), str(pause)]
    if hold:
        args.append("hold")
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_sigkill_loses_no_answer_and_resume_continues(session_db):
    path, session_id = session_db
    process = worker(path, session_id, count=12, pause=0.0)
    seen = []
    while len(seen) < 5:
        line = process.stdout.readline()
        assert line, process.stderr.read()
        seen.append(int(line.split()[1]))
    os.kill(process.pid, signal.SIGKILL)  # mid-stream: it may be committing the next answer
    process.wait(timeout=10)
    assert process.returncode == -signal.SIGKILL

    with Store.open(path, create=False) as store:
        session = TeachingSession.resume(store, session_id)
        answered = [q for q in session.queries if q.answer is not None]
        assert len(answered) >= len(seen)
        assert [q.index for q in answered] == list(range(len(answered)))  # in order, no gaps
        for q in answered:  # every answer has its labels, for every demo
            for demo in session.demo_ids:
                a, b = sorted((demo, q.scene_id))
                rows = store.query(
                    "SELECT y FROM labels WHERE scene_a = ? AND scene_b = ? AND source = 'teacher'",
                    (a, b),
                )
                assert rows == [(int(q.index % 2 == 0),)]
        assert session.current.index == len(answered)
        session.answer(True)  # resume where it stopped
        assert session.queries[len(answered)].answer is True


def test_killed_while_holding_then_resumed(session_db):
    path, session_id = session_db
    process = worker(path, session_id, count=4, pause=0.0, hold=True)
    lines = [process.stdout.readline().strip() for _ in range(5)]
    assert lines[-1] == "done"
    process.kill()
    process.wait(timeout=10)
    with Store.open(path, create=False) as store:
        session = TeachingSession.resume(store, session_id)
        assert [q.answer for q in session.queries[:5]] == [True, False, True, False, None]
        assert session.current.index == 4


def test_reader_and_writer_at_once(session_db, capsys):
    """A worker process answers while this process lists sessions through the CLI."""
    path, session_id = session_db
    process = worker(path, session_id, count=12, pause=0.1)
    assert process.stdout.readline().startswith("answered 0")  # the worker is mid-session
    listings = []
    while process.poll() is None:
        code, out, err = run_main(capsys, "sessions", "list", "--json", "--db", str(path))
        assert code == 0, err
        listings.append(json.loads(out))
    out, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    assert out.splitlines()[-1] == "done" and len(out.splitlines()) == 12  # 11 more + done
    keys = {"id", "relation", "teacher", "status", "started", "queries", "answered", "eps_nn"}
    for listing in listings:
        assert [row["id"] for row in listing] == [session_id]
        assert set(listing[0]) == keys | {"decision"}
    answered = [listing[0]["answered"] for listing in listings]
    assert answered == sorted(answered) and any(0 < n < 12 for n in answered)
    # and a listing from a process of its own, through the installed entry point
    result = subprocess.run(
        [sys.executable, "-m", "teachbot", "sessions", "list", "--json", "--db", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0 and json.loads(result.stdout)[0]["answered"] == 12
    with Store.open(path, create=False) as store:
        assert TeachingSession.resume(store, session_id).finished_asking
