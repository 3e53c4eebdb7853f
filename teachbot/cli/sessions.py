"""``teachbot sessions list`` / ``show ID``: review past teaching sessions."""

from __future__ import annotations

import click
from rich.console import Console
from rich.table import Table

from teachbot.cli.common import db_option, default_db_path, emit_json, info, json_option
from teachbot.store import Store
from teachbot.store.review import session_report, session_summary


def _percent(value: float | None) -> str:
    return "—" if value is None else f"{value:.0%}"


def _open(db_path) -> Store:
    return Store.open(db_path or default_db_path(), progress=info)


@click.group()
def sessions() -> None:
    """Review past teaching sessions (`list`, `show ID`)."""


@sessions.command("list")
@db_option
@json_option
def list_sessions(db_path, as_json: bool) -> None:
    """List every teaching session in the database.

    \b
    Example:
      teachbot sessions list
      teachbot sessions list --json --db other.sqlite
    """
    with _open(db_path) as store:
        rows = [session_summary(store, i) for i in store.session_ids()]
    if as_json:
        emit_json(rows)
        return
    if not rows:
        info("no teaching sessions yet: start one with `teachbot teach`")
        return
    table = Table(title="Teaching sessions")
    for column in (
        "id",
        "relation",
        "teacher",
        "status",
        "started",
        "answered",
        "ε_NN",
        "decision",
    ):
        table.add_column(
            column, justify="right" if column in ("id", "answered", "ε_NN") else "left"
        )
    for row in rows:
        table.add_row(
            str(row["id"]),
            row["relation"],
            row["teacher"],
            row["status"],
            row["started"][:16].replace("T", " "),
            f"{row['answered']}/{row['queries']}",
            _percent(row["eps_nn"]),
            row["decision"] or "—",
        )
    Console().print(table)


@sessions.command("show")
@click.argument("session_id", type=int)
@db_option
@json_option
def show_session(session_id: int, db_path, as_json: bool) -> None:
    """Show one session: demos, every query and its answer, ε_NN, decision, results.

    \b
    Example:
      teachbot sessions show 3
      teachbot sessions show 3 --json
    """
    with _open(db_path) as store:
        report = session_report(store, session_id)
    if as_json:
        emit_json(report)
        return
    console = Console()
    counts = report["counts"]
    console.print(
        f"[bold]Session {report['id']}[/bold]: '{report['relation']}' taught by "
        f"{report['teacher']} — {report['status']}\n"
        f"started {report['started']}, ended {report['ended'] or '—'}; "
        f"{report['neighbours']} neighbours per demo, preset {report['preset']}\n"
        f"answers: {counts['yes']} yes, {counts['no']} no, {counts['skipped']} skipped, "
        f"{counts['unanswered']} unanswered; ε_NN {_percent(report['eps_nn'])}; "
        f"decision: {report['decision'] or '—'}"
    )
    metric = report["metric"]
    if metric:
        kind = "prior" if metric["is_prior"] else "local"
        console.print(f"metric: #{metric['id']} {metric['kind']} ({kind})")
    demos = Table(title="Demonstrations")
    for column in ("#", "scene", "name", "reference", "object"):
        demos.add_column(column)
    for demo in report["demos"]:
        demos.add_row(
            str(demo["index"]),
            str(demo["scene_id"]),
            demo["name"],
            demo["reference"],
            demo["object"],
        )
    console.print(demos)
    queries = Table(title="Queries")
    for column in ("#", "demo", "rank", "scene", "relation", "distance", "answer"):
        queries.add_column(column)
    for q in report["queries"]:
        queries.add_row(
            str(q["index"]),
            str(q["demo_index"]),
            str(q["rank"] + 1),
            f"{q['scene_id']} {q['scene']}",
            q["scene_relation"] or "—",
            f"{q['distance']:.4f}",
            q["answer"] or "—",
        )
    console.print(queries)
    if report["results"]:
        results = Table(title="Imitation results")
        for column in ("#", "reference", "object", "translation", "loss", "free", "score"):
            results.add_column(column)
        for r in report["results"]:
            t = ", ".join(f"{v:.3f}" for v in r["pose"]["translation"])
            results.add_row(
                str(r["id"]),
                r["reference_model"],
                r["object_model"],
                t,
                f"{r['loss']:.4f}",
                "yes" if r["collision_free"] else "no",
                "—" if r["score"] is None else f"{r['score']:g}",
            )
        console.print(results)
        from teachbot.imitation import options_summary

        for r in report["results"]:
            searched = options_summary(r["search_options"])
            console.print(f"result {r['id']} searched with {searched}", markup=False)
    if report["labels"]:
        console.print(
            "labels in Y: " + ", ".join(f"{n} {src}" for src, n in sorted(report["labels"].items()))
        )
