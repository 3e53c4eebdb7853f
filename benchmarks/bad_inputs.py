"""Sweep of bad and edge-case inputs across the CLI, scene and mesh files, database files,
imports and metric files (issue 18).

Every case runs ``python -m teachbot ...`` in a process of its own (with a time limit) in a
scratch folder, or calls `load_metric` for a crafted metric file, and is judged:

* ``ok``: a bad input ended in exactly one line on stderr starting with ``error:`` and exit
  code 2, or a good input ended in exit 0 with what it should print;
* every file of the scratch folder is hashed before and after: a case that changes a file
  it has no business changing fails, whatever its exit code.

Prints one line per failing case and a summary, and writes ``bad_inputs.json`` beside this
script (or ``--out``).  ``python benchmarks/bad_inputs.py [--only WORD]``.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import pickle
import shutil
import sqlite3
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
TIMEOUT = 120


@dataclass
class Case:
    name: str
    args: list[str] | None  # teachbot arguments; None: `check` does the work in-process
    expect: str = "error"  # "error" (one line, exit 2) or "ok" (exit 0)
    message: str = ""  # must appear in the error line / the output
    may_change: tuple[str, ...] = ()  # files (relative to the scratch folder) it may write
    env: dict[str, str] = field(default_factory=dict)
    check: Callable[[], tuple[bool, str]] | None = None


def digest(folder: Path) -> dict[str, str]:
    found = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file() and not path.is_symlink():
            found[str(path.relative_to(folder))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


# --------------------------------------------------------------------------- fixtures


def scene(ref="builtin:box", obj="builtin:cylinder", translation=(0.0, 0.0, 0.12), **extra):
    data = {
        "format": "teachbot-scene/1",
        "name": "s",
        "reference": {"model": ref, "rotation": [1, 0, 0, 0]},
        "object": {"model": obj, "translation": list(translation), "rotation": [1, 0, 0, 0]},
    }
    data.update(extra)
    return json.dumps(data)


def small_database(path: Path, session_names: tuple[str, str] = ("on top", "ada")) -> None:
    """A real (small) teachbot database: 12 built-in scenes, a χ² prior, one finished session."""
    from teachbot.geometry import Pose
    from teachbot.metrics import baseline
    from teachbot.scene import Placement, Scene
    from teachbot.store import Store
    from teachbot.store.building import populate
    from teachbot.teaching import TeachingSession

    scenes = []
    for i in range(12):
        height = 0.12 + 0.01 * i if i < 6 else 0.0
        side = 0.0 if i < 6 else 0.15 + 0.01 * i
        scenes.append(
            Scene(
                f"s{i}",
                Placement("builtin:box", Pose()),
                Placement("builtin:cylinder", Pose(np.array([side, 0.0, height]))),
                relation="on top" if i < 6 else "beside",
            )
        )
    X = np.array([s.descriptor() for s in scenes])
    store = Store.create_empty(path)
    populate(store, scenes, X, baseline("chi2"))
    demo = Scene(
        "demo",
        Placement("builtin:box", Pose()),
        Placement("builtin:cylinder", Pose(np.array([0.01, 0.0, 0.125]))),
    )
    session = TeachingSession.start(store, *session_names, [demo], 3)
    while not session.finished_asking:
        session.answer(True)
    session.finish()
    store.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    store.close()


def edit_db(path: Path, *statements: str, parameters=()) -> None:
    connection = sqlite3.connect(path, isolation_level=None)
    connection.execute("PRAGMA foreign_keys = OFF")
    for i, statement in enumerate(statements):
        connection.execute(statement, parameters if i == len(statements) - 1 else ())
    connection.close()


def binary_stl(path: Path, claimed: int, keep: int | None = None) -> None:
    import trimesh

    from teachbot.geometry import box_mesh

    data = trimesh.exchange.stl.export_stl(box_mesh([0.1, 0.1, 0.1]))
    data = data[:80] + struct.pack("<I", claimed) + data[84:]
    path.write_bytes(data if keep is None else data[:keep])


def metric_blob(header: object, **arrays) -> bytes:
    raw = header if isinstance(header, bytes) else json.dumps(header).encode()
    buffer = io.BytesIO()
    np.savez(buffer, header=np.frombuffer(raw, np.uint8), **arrays)
    return buffer.getvalue()


def lmnn_header(**params):
    return {
        "format": "teachbot-metric",
        "version": 1,
        "kind": "lmnn",
        "params": {"k": 3, **params},
        "block_sizes": [18, 18, 3],
    }


def metric_case(name: str, blob: bytes, good: bool = False) -> Case:
    def check() -> tuple[bool, str]:
        from teachbot.errors import InputError
        from teachbot.metrics import load_metric

        started = time.perf_counter()
        try:
            metric = load_metric(blob)
        except InputError as exc:
            ok = not good and time.perf_counter() - started < 5
            return ok, f"InputError: {str(exc)[:120]}"
        except Exception as exc:
            return False, f"{type(exc).__name__}: {str(exc)[:120]}"
        if not good:
            return False, "loaded"
        X = np.full((3, 39), 1 / 18)
        return bool(np.all(np.isfinite(metric.pairwise(X)))), "loaded and measured"

    return Case(f"metric file: {name}", None, "ok" if good else "error", check=check)


# --------------------------------------------------------------------------- the cases


def build_cases(work: Path) -> list[Case]:
    (work / "scenes").mkdir()
    (work / "elsewhere").mkdir()
    (work / "sp ace").mkdir()
    from teachbot.geometry import box_mesh

    box_mesh([0.1, 0.1, 0.1]).export(work / "elsewhere" / "box.obj")
    box_mesh([0.1, 0.1, 0.1]).export(work / "scenes" / "box.obj")
    scenes = {
        "good": scene(),
        "good-mesh": scene(obj="box.obj"),
        "far": scene(translation=(1e308, 0, 0)),
        "101m": scene(translation=(101, 0, 0)),
        "nan": scene().replace('"translation": [0.0, 0.0, 0.12]', '"translation": [NaN, 0, 0]'),
        "inf": scene().replace(
            '"translation": [0.0, 0.0, 0.12]', '"translation": [Infinity, 0, 0]'
        ),
        "quat": scene().replace('"rotation": [1, 0, 0, 0]}}', '"rotation": [2, 0, 0, 0]}}'),
        "garbage": "{{{ not json",
        "empty": "",
        "list": "[1, 2, 3]",
        "deep": '{"format": "teachbot-scene/1", "reference": ' + "[" * 100_000 + "]" * 100_000,
        "bigint": scene().replace("0.12]", "1" + "0" * 5000 + "]"),
        "missing-object": json.dumps({"format": "teachbot-scene/1", "reference": {}}),
        "wrong-format": scene().replace("teachbot-scene/1", "other/9"),
        "outside-relative": scene(obj="../elsewhere/box.obj"),
        "outside-absolute": scene(obj=str(work / "elsewhere" / "box.obj")),
        "passwd": scene(obj="/etc/passwd"),
        "long-model": scene(obj="a" * 5000 + ".obj"),
        "nul-model": scene(obj="a\u0000b.obj"),
        "unknown-builtin": scene(obj="builtin:no_such_thing"),
        "markup-name": scene(name="[/]\u001b[2J"),
        "txt-model": scene(obj="notes.txt"),
        "truncated-stl": scene(obj="cut.stl"),
        "claims-stl": scene(obj="claims.stl"),
        "dot": scene(obj="dot.obj"),
        "tiny": scene(obj="tiny.obj"),
        "huge": scene(obj="huge.obj"),
        "many-faces": scene(obj="many.obj"),
    }
    for name, text in scenes.items():
        (work / "scenes" / f"{name}.json").write_text(text)
    (work / "scenes" / "notes.txt").write_text("hello")
    binary_stl(work / "scenes" / "cut.stl", 12, keep=300)
    binary_stl(work / "scenes" / "claims.stl", 10**9, keep=84)
    (work / "scenes" / "dot.obj").write_text("v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n")
    tiny = box_mesh([0.1, 0.1, 0.1])
    tiny.apply_scale(1e-30)
    tiny.export(work / "scenes" / "tiny.obj")
    huge = box_mesh([0.1, 0.1, 0.1])
    huge.apply_scale(1e30)
    huge.export(work / "scenes" / "huge.obj")
    lines = [f"v {0.001 * i} 0 0" for i in range(300)] + ["v 0 0.1 0"]
    lines += [f"f {i + 1} {i + 2} 301" for i in range(299)]
    (work / "scenes" / "many.obj").write_text("\n".join(lines) + "\n")
    (work / "sp ace" / "ok.json").write_text(scene())
    os.mkfifo(work / "scenes" / "fifo.json")

    s = lambda name: str(work / "scenes" / f"{name}.json")  # noqa: E731
    cases = [
        Case("describe a good scene", ["describe", s("good")], "ok", "iros2017"),
        Case("describe a good mesh scene", ["describe", s("good-mesh")], "ok", "iros2017"),
        Case("describe a path with spaces", ["describe", str(work / "sp ace" / "ok.json")], "ok"),
        Case("scene in a FIFO", ["describe", s("fifo")], message="not a regular file"),
        Case("scene is a folder", ["describe", str(work / "scenes")], message="not a regular"),
        Case("scene missing", ["describe", s("nope")], message="file not found"),
        Case(
            "outside mesh allowed",
            ["--allow-outside-meshes", "describe", s("outside-relative")],
            "ok",
        ),
    ]
    messages = {
        "far": "within 100 m",
        "101m": "within 100 m",
        "nan": "finite",
        "inf": "finite",
        "quat": "unit quaternion",
        "garbage": "not valid JSON",
        "empty": "not valid JSON",
        "list": "JSON object",
        "deep": "not a scene file",
        "bigint": "not a scene file",
        "missing-object": "missing",
        "wrong-format": "expected",
        "outside-relative": "--allow-outside-meshes",
        "outside-absolute": "--allow-outside-meshes",
        "passwd": "--allow-outside-meshes",
        "long-model": "at most 4096",
        "nul-model": "unusable path",
        "unknown-builtin": "no_such_thing",
        "txt-model": "unsupported mesh format",
        "truncated-stl": "truncated binary STL",
        "claims-stl": "truncated binary STL",
        "dot": "dot.obj",
        "tiny": "tiny.obj",
        "huge": "huge.obj",
    }
    cases += [Case(f"scene: {n}", ["describe", s(n)], message=m) for n, m in messages.items()]
    cases += [
        Case("scene: markup in the name", ["describe", s("markup-name")], "ok"),
        Case(
            "mesh over the face limit",
            ["describe", s("many-faces")],
            message="TEACHBOT_MAX_MESH_FACES",
            env={"TEACHBOT_MAX_MESH_FACES": "100"},
        ),
        Case(
            "mesh over the size limit",
            ["describe", s("good-mesh")],
            message="TEACHBOT_MAX_MESH_BYTES",
            env={"TEACHBOT_MAX_MESH_BYTES": "100"},
        ),
        Case(
            "mesh limit not a number",
            ["describe", s("good-mesh")],
            env={"TEACHBOT_MAX_MESH_BYTES": "x"},
        ),
    ]
    for leaf in ("1e-5", "0", "-0.03", "inf", "nan", "abc", "2"):
        cases.append(
            Case(
                f"describe --leaf {leaf}", ["describe", "--leaf", leaf, s("good")], message="--leaf"
            )
        )
    cases.append(Case("describe --leaf 0.05", ["describe", "--leaf", "0.05", s("good")], "ok"))

    # -------------------------------------------------------------- databases
    good = work / "good.sqlite"
    small_database(good)
    odd = work / "odd.sqlite"
    small_database(
        odd, ("[/]on [b]top\u001b]0;x\u0007", "\u001b[2J[@click=app.quit]eve" + "x" * 100_000)
    )
    for name, args, message in [
        ("sessions list", ["sessions", "list", "--db", str(good)], "Teaching sessions"),
        ("sessions show 1", ["sessions", "show", "1", "--db", str(good)], "Session 1"),
        ("sessions list --json", ["sessions", "list", "--json", "--db", str(good)], '"teacher"'),
        ("markup names: list", ["sessions", "list", "--db", str(odd)], "[/]on"),
        ("markup names: show", ["sessions", "show", "1", "--db", str(odd)], "[/]on [b]top"),
    ]:
        cases.append(Case(name, args, "ok", message))
    for name, args, message in [
        ("sessions show -1", ["sessions", "show", "-1", "--db", str(good)], "-1"),
        ("sessions show abc", ["sessions", "show", "abc", "--db", str(good)], "abc"),
        ("sessions show 999", ["sessions", "show", "999", "--db", str(good)], "no session"),
        ("view --session 999", ["view", "--session", "999", "--db", str(good)], "no session"),
        ("view nothing", ["view"], "nothing to show"),
        ("view --listen name", ["view", "--listen", "example.com", s("good")], "--listen"),
        (
            "view --meshcat web url",
            ["view", "--meshcat", "http://127.0.0.1:7000/static/", s("good")],
            "zmq",
        ),
        (
            "teach --demos missing",
            ["teach", "--db", str(good), "--no-viewer", "--demos", s("nope")],
            "no such",
        ),
        (
            "teach --resume --demos",
            ["teach", "--db", str(good), "--no-viewer", "--resume", "--demos", s("good")],
            "--resume",
        ),
        ("teach extra files", ["teach", "--db", str(good), s("good")], "--demos"),
    ]:
        cases.append(Case(name, args, message=message))

    fifo = work / "db.fifo"
    os.mkfifo(fifo)
    (work / "afile").write_text("x")
    (work / "adir.sqlite").mkdir()
    (work / "garbage.sqlite").write_bytes(bytes(range(256)) * 64)
    (work / "empty.sqlite").write_bytes(b"")
    foreign = work / "foreign.sqlite"
    with sqlite3.connect(foreign) as connection:
        connection.execute("CREATE TABLE photos(id INTEGER PRIMARY KEY)")
    connection.close()
    newer = work / "newer.sqlite"
    shutil.copy(good, newer)
    edit_db(newer, "PRAGMA user_version = 99")
    columns = work / "columns.sqlite"
    shutil.copy(good, columns)
    edit_db(
        columns,
        "PRAGMA journal_mode = DELETE",
        "DROP TABLE answer_log",
        "CREATE TABLE answer_log(id INTEGER PRIMARY KEY, what TEXT)",
    )
    bad_dbs = {
        "a FIFO": (str(fifo), "named pipe"),
        # Each command says it in its own words; all name the file that is in the way.
        "under a regular file": (str(work / "afile" / "db.sqlite"), "afile"),
        "a folder": (str(work / "adir.sqlite"), "adir.sqlite"),
        "garbage": (str(work / "garbage.sqlite"), "not an SQLite file"),
        "empty": (str(work / "empty.sqlite"), "not an SQLite file"),
        "foreign": (str(foreign), "application id"),
        "newer": (str(newer), "newer"),
        "wrong columns": (str(columns), "lacks columns"),
    }
    for name, (path, message) in bad_dbs.items():
        for command in (["sessions", "list"], ["retrain", "--json"], ["db", "import", str(good)]):
            cases.append(
                Case(
                    f"--db {name}: {command[0]} {command[1]}",
                    [*command, "--db", path],
                    message=message,
                )
            )
        cases.append(
            Case(
                f"TEACHBOT_DB {name}",
                ["sessions", "list"],
                message=message,
                env={"TEACHBOT_DB": path},
            )
        )
    for seed in ("-1", str(2**32), "abc", "1e3"):
        cases.append(
            Case(
                f"retrain --seed {seed}",
                ["retrain", "--seed", seed, "--db", str(good)],
                message="--seed",
            )
        )
    for args, message in [
        (["dataset", "generate", "--out", str(work / "ds"), "--scenes", "0"], "--scenes"),
        (["dataset", "generate", "--out", str(work / "ds"), "--scenes", "1000000000"], "--scenes"),
        (["dataset", "generate", "--out", str(work / "ds"), "--held-out", "-1"], "--held-out"),
        (["dataset", "generate", "--out", str(work / "ds"), "--seed", "-1"], "--seed"),
        (
            ["dataset", "preview", str(work), "--out", str(work / "p.png"), "--per-relation", "0"],
            "--per-relation",
        ),
        (["eval", "knn", "--k", "0"], "--k"),
        (["eval", "knn", "--k", "1000000"], "--k"),
        (["eval", "knn", "--splits", "0"], "--splits"),
        (["eval", "generalize", "--orders", "0"], "--orders"),
        (["eval", "generalize", "--orders", "1000000000"], "--orders"),
        (["eval", "generalize", "--workers", "0"], "--workers"),
        (["eval", "generalize", "--workers", "100000"], "--workers"),
        (["nosuchcommand"], "No such command"),
    ]:
        cases.append(Case(" ".join(args[:2]) + " " + " ".join(args[-2:]), args, message=message))

    # -------------------------------------------------------------- imports
    def there(name: str, *statements: str, parameters=()) -> str:
        path = work / f"import-{name}.sqlite"
        shutil.copy(good, path)
        edit_db(path, "UPDATE sessions SET uid = uid || '-other'")
        if statements:
            edit_db(path, *statements, parameters=parameters)
        return str(path)

    demo = "(SELECT id FROM scenes WHERE session_id IS NOT NULL LIMIT 1)"
    loose = [
        "CREATE TABLE loose AS SELECT * FROM sessions",
        "DROP TABLE sessions",
        "ALTER TABLE loose RENAME TO sessions",
    ]
    imports = {
        "descriptor of the wrong length": (
            [f"UPDATE descriptors SET vector = ? WHERE scene_id = {demo}"],
            (np.zeros(5).tobytes(),),
            "descriptors row",
        ),
        "descriptor with NaN": (
            [f"UPDATE descriptors SET vector = ? WHERE scene_id = {demo}"],
            (np.full(39, np.nan).tobytes(),),
            "NaN",
        ),
        "garbage scene JSON": (
            [f"UPDATE scenes SET scene_json = 'garbage' WHERE id = {demo}"],
            (),
            "scenes row",
        ),
        "scene 1e308 away": (
            [
                "UPDATE scenes SET scene_json = replace(scene_json, '\"translation\": [0.01',"
                f" '\"translation\": [1e308') WHERE id = {demo}"
            ],
            (),
            "within 100 m",
        ),
        "/etc/passwd as a mesh": (
            ["UPDATE objects SET spec = '/etc/passwd' WHERE id = (SELECT MIN(id) FROM objects)"],
            (),
            "/etc/passwd",
        ),
        "a raw pickle as a metric": (
            ["UPDATE metrics SET blob = ?"],
            (pickle.dumps([1]),),
            "metrics row",
        ),
        "a 4,300-digit integer in a metric": (
            ["UPDATE metrics SET blob = ?"],
            (
                metric_blob(
                    b'{"format": "teachbot-metric", "version": 1, "kind": "chi2", "params": {"k": '
                    + b"9" * 5000
                    + b"}}"
                ),
            ),
            "metrics row",
        ),
        "duplicate session uid": (
            [
                *loose,
                "INSERT INTO sessions SELECT id + 100, uid, relation, teacher, status, started,"
                " ended, neighbours, preset, leaf, eps_nn, decision, prior_metric_id,"
                " local_metric_id, demos FROM sessions",
            ],
            (),
            "appears 2 times",
        ),
        "finished session without demos": (
            ["UPDATE sessions SET demos = '[]'"],
            (),
            "without demos",
        ),
        "label naming no scene": (
            ["UPDATE labels SET scene_b = 99999 WHERE id = (SELECT MAX(id) FROM labels)"],
            (),
            "labels row",
        ),
        "answer that is not an answer": (
            [
                "CREATE TABLE loose AS SELECT * FROM queries",
                "DROP TABLE queries",
                "ALTER TABLE loose RENAME TO queries",
                "UPDATE queries SET answer = 'maybe'",
            ],
            (),
            "queries row",
        ),
    }
    for name, (statements, parameters, message) in imports.items():
        path = there(name.replace(" ", "-").replace("/", ""), *statements, parameters=parameters)
        target = work / f"target-{len(cases)}.sqlite"
        shutil.copy(good, target)
        cases.append(
            Case(f"db import: {name}", ["db", "import", path, "--db", str(target)], message=message)
        )
    good_other = there("good")
    target = work / "target-good.sqlite"
    shutil.copy(good, target)
    cases.append(
        Case(
            "db import: a good database",
            ["db", "import", good_other, "--db", str(target), "--json"],
            "ok",
            '"imported": 1',
            may_change=(target.name, target.name + "-wal", target.name + "-shm"),
        )
    )
    cases.append(
        Case("db import: itself", ["db", "import", str(good), "--db", str(good)], message="itself")
    )
    cases.append(
        Case(
            "db import: missing",
            ["db", "import", str(work / "none.sqlite"), "--db", str(good)],
            message="no database",
        )
    )
    cases.append(
        Case(
            "db import: a FIFO",
            ["db", "import", str(fifo), "--db", str(good)],
            message="named pipe",
        )
    )

    # -------------------------------------------------------------- metric files
    from teachbot.metrics import LMNN, baseline

    rng = np.random.default_rng(0)
    X = rng.dirichlet(np.ones(18), 12)
    X = np.hstack([X, rng.dirichlet(np.ones(18), 12), rng.dirichlet(np.ones(3), 12)])
    Y = (np.arange(12)[:, None] % 2 == np.arange(12)[None, :] % 2).astype(float)
    cases.append(
        metric_case("a fitted LMNN", LMNN(max_iter=5, max_outer=1).fit(X, Y).to_bytes(), good=True)
    )
    cases.append(metric_case("a baseline", baseline("chi2").to_bytes(), good=True))
    eye = np.eye(39)
    nested = (
        b'{"format": "teachbot-metric", "version": 1, "kind": "lmnn", "params": ' + b"[" * 100_000
    )
    crafted = {
        "a raw pickle": pickle.dumps({"L": eye}),
        "deeply nested header": metric_blob(nested, L=eye),
        "4,300-digit integer": metric_blob(
            b'{"format": "teachbot-metric", "version": 1, "kind": "lmnn", "params": {"k": '
            + b"9" * 5000
            + b'}, "block_sizes": [18, 18, 3]}',
            L=eye,
        ),
        "L = 1e308": metric_blob(lmnn_header(), L=np.full((39, 39), 1e308)),
        "L = 0": metric_blob(lmnn_header(), L=np.zeros((39, 39))),
        "k = -5": metric_blob(lmnn_header(k=-5), L=eye),
        "k = 'abc'": metric_blob(lmnn_header(k="abc"), L=eye),
        "max_iter = 1e12": metric_blob(lmnn_header(max_iter=1e12), L=eye),
        "a million one-node trees": metric_blob(
            {**lmnn_header(), "kind": "gb-lmnn"},
            L=eye[:1],
            tree_offsets=np.arange(1_000_001),
            tree_left=np.full(1_000_000, -1),
            tree_right=np.full(1_000_000, -1),
            tree_feature=np.full(1_000_000, -2),
            tree_threshold=np.full(1_000_000, -2.0),
            tree_value=np.zeros((1_000_000, 1)),
        ),
        "no block sizes": metric_blob(
            {k: v for k, v in lmnn_header().items() if k != "block_sizes"}, L=eye
        ),
        "huge block sizes": metric_blob({**lmnn_header(), "block_sizes": [10**9]}, L=eye),
        "not an archive": b"\x00" * 100,
    }
    cases += [metric_case(name, blob) for name, blob in crafted.items()]
    return cases


# --------------------------------------------------------------------------- running


def run_case(case: Case, work: Path) -> tuple[bool, str, float]:
    started = time.perf_counter()
    if case.check is not None:
        ok, detail = case.check()
        return ok, detail, time.perf_counter() - started
    before = digest(work)
    env = {**os.environ, "PYTHONPATH": str(ROOT), **case.env}
    env.pop("TEACHBOT_DB", None) if "TEACHBOT_DB" not in case.env else None
    try:
        result = subprocess.run(
            [sys.executable, "-m", "teachbot", *case.args],
            capture_output=True,
            text=True,
            timeout=TIMEOUT,
            cwd=work,
            env=env,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        return False, f"no answer within {TIMEOUT} s", time.perf_counter() - started
    seconds = time.perf_counter() - started
    after = digest(work)
    changed = sorted(
        name
        for name in set(before) | set(after)
        if before.get(name) != after.get(name) and name not in case.may_change
    )
    if changed:
        return False, f"changed {changed[:3]}", seconds
    lines = result.stderr.strip().splitlines()
    if case.expect == "error":
        ok = (
            result.returncode == 2
            and len(lines) == 1
            and lines[0].startswith("error: ")
            and case.message in lines[0]
        )
        return ok, f"exit {result.returncode}: {' | '.join(lines)[:200]}", seconds
    ok = result.returncode == 0 and case.message in result.stdout + result.stderr
    ok = ok and "\x1b" not in result.stdout and "\x07" not in result.stdout
    return ok, f"exit {result.returncode}: {' | '.join(lines)[-200:]}", seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", default=None, help="run the cases whose name has this word")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("bad_inputs.json"))
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="teachbot-sweep-"))
    try:
        cases = build_cases(work)
        if args.only:
            cases = [c for c in cases if args.only in c.name]
        results = []
        for case in cases:
            ok, detail, seconds = run_case(case, work)
            results.append(
                {"case": case.name, "ok": ok, "detail": detail, "seconds": round(seconds, 2)}
            )
            if not ok:
                print(f"FAIL  {case.name}: {detail}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    passed = sum(r["ok"] for r in results)
    summary = {
        "cases": len(results),
        "ok": passed,
        "failed": len(results) - passed,
        "seconds": round(sum(r["seconds"] for r in results), 1),
    }
    print(json.dumps(summary))
    args.out.write_text(json.dumps({"summary": summary, "results": results}, indent=1) + "\n")
    return 0 if passed == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
