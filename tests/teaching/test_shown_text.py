"""Names with markup, escapes or megabytes are printed as short plain text by the CLI."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from standin import make_store, run_main

from teachbot.store.schema import now

TEACHER = "\x1b]0;pwned\x07\x1b[2J[/]eve" + "x" * 5_000_000
RELATION = "[b]on[/] top [@click=app.quit]"


@pytest.fixture
def db(tmp_path):
    path = tmp_path / "db.sqlite"
    store, _ = make_store(path, np.arange(4.0), ["a", "a", "b", "b"])
    store.execute(
        "INSERT INTO sessions(uid, relation, teacher, status, started, neighbours, preset, leaf)"
        " VALUES ('u1', ?, ?, 'finished', ?, 8, 'iros2017', 0.03)",
        (RELATION, TEACHER, now()),
    )
    store.close()
    return path


@pytest.mark.parametrize("command", [["sessions", "list"], ["sessions", "show", "1"]])
def test_names_are_plain_text(db, capsys, command):
    started = time.perf_counter()
    code, out, err = run_main(capsys, *command, "--db", str(db))
    assert time.perf_counter() - started < 20
    assert code == 0, err
    assert "\x1b" not in out and "\x07" not in out
    assert "pwned" not in out
    flat = "".join(out.split()).replace("│", "")
    # The markup is shown literally (the list shortens names in the middle).
    assert "[b]on[/]" in flat and "[/]e" in flat
    assert len(out) < 20_000


def test_json_keeps_the_stored_text(db, capsys):
    code, out, _ = run_main(capsys, "sessions", "show", "1", "--json", "--db", str(db))
    assert code == 0
    assert json.loads(out)["relation"] == RELATION
