"""``teachbot sessions list`` / ``show ID`` / ``delete ID``: review past teaching sessions."""

from __future__ import annotations

import sys

import click
from rich.console import Console
from rich.table import Table

from teachbot.cli.common import db_option, default_db_path, emit_json, info, json_option
from teachbot.errors import InputError
from teachbot.store import Store
from teachbot.store.review import session_report, session_summary
from teachbot.text import clean_text, escape_markup, plain_text
from teachbot.tui.records import model_name, score_words


def _percent(value: float | None) -> str:
    return "—" if value is None else f"{value:.0%}"


def _short(text: str, width: int) -> str:
    """Long names shortened in the middle, so a row stays on one line at 80 columns."""
    from teachbot.tui.records import middle_ellipsis

    # Names come from people and files: printable, shortened, then shown as text by Rich.
    return escape_markup(middle_ellipsis(clean_text(text), width))


def _open(db_path) -> Store:
    return Store.open(db_path or default_db_path(), progress=info)


@click.group()
def sessions() -> None:
    """Review past teaching sessions (`list`, `show ID`, `delete ID`)."""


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
    # One line per session at 80 columns: long names shortened in the middle (…).
    table = Table(title="Teaching sessions", box=None, pad_edge=False, header_style="bold")
    for column in ("id", "relation", "teacher", "status", "started", "answered", "ε_NN"):
        table.add_column(
            column,
            justify="right" if column in ("id", "answered", "ε_NN") else "left",
            no_wrap=True,
        )
    for row in rows:
        eps = _percent(row["eps_nn"])
        table.add_row(
            str(row["id"]),
            _short(row["relation"], 18),
            _short(row["teacher"], 8),
            row["status"],
            row["started"][5:16].replace("T", " "),
            f"{row['answered']}/{row['queries']}",
            eps if not row["decision"] else f"{eps} {row['decision']}",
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
    _print_header(console, report)
    console.print(_demos_table(report["demos"]))
    console.print(_queries_table(report["queries"]))
    if report["results"]:
        _print_results(console, report["results"])
    _print_labels(console, report)


def _print_header(console: Console, report: dict) -> None:
    """Who taught what, when, the answer counts, ε_NN, the decision and the metric."""
    counts = report["counts"]
    console.print(
        f"[bold]Session {report['id']}[/bold]: '{plain_text(report['relation'])}' taught by "
        f"{plain_text(report['teacher'])} — {plain_text(report['status'])}\n"
        f"started {plain_text(report['started'])}, ended {plain_text(report['ended'] or '—')}; "
        f"{report['neighbours']} neighbours per demo, preset {plain_text(report['preset'])}\n"
        f"answers: {counts['yes']} yes, {counts['no']} no, {counts['skipped']} skipped, "
        f"{counts['unanswered']} unanswered; ε_NN {_percent(report['eps_nn'])}; "
        f"decision: {plain_text(report['decision'] or '—')}"
    )
    metric = report["metric"]
    if metric:
        kind = "prior" if metric["is_prior"] else "local"
        console.print(f"metric: #{metric['id']} {plain_text(metric['kind'])} ({kind})")


def _demos_table(demos: list[dict]) -> Table:
    table = Table(title="Demonstrations")
    for column in ("#", "scene", "name", "reference", "object"):
        table.add_column(column)
    for demo in demos:
        table.add_row(
            str(demo["index"] + 1),
            str(demo["scene_id"]),
            plain_text(demo["name"]),
            plain_text(demo["reference"]),
            plain_text(demo["object"]),
        )
    return table


def _queries_table(queries: list[dict]) -> Table:
    table = Table(title="Queries")
    for column in ("#", "demo", "rank", "scene", "relation", "distance", "answer"):
        table.add_column(column)
    for q in queries:
        table.add_row(
            str(q["index"] + 1),
            str(q["demo_index"] + 1),
            str(q["rank"] + 1),
            f"{q['scene_id']} {plain_text(q['scene'])}",
            plain_text(q["scene_relation"] or "—"),
            f"{q['distance']:.4f}",
            plain_text(q["answer"] or "—"),
        )
    return table


def _print_results(console: Console, found: list[dict]) -> None:
    """The imitation results as a table, then the search options of each."""
    results = Table(title="Imitation results")
    for column in ("#", "reference", "object", "translation (m)", "loss", "free", "score"):
        results.add_column(column, no_wrap=True)
    for number, r in enumerate(found, start=1):
        t = " ".join(f"{v:+.2f}" for v in r["pose"]["translation"])
        results.add_row(
            str(number),
            _short(model_name(r["reference_model"]), 14),
            _short(model_name(r["object_model"]), 14),
            t,
            f"{r['loss']:.3f}",
            "yes" if r["collision_free"] else "no",
            score_words(r["score"]),
        )
    console.print(results)
    from teachbot.imitation import options_summary

    for r in found:
        searched = options_summary(r["search_options"])
        console.print(f"result {r['id']} searched with {searched}", markup=False)


def _print_labels(console: Console, report: dict) -> None:
    """The labels in Y by source, and the results placed in the database as scenes."""
    if report["labels"]:
        console.print(
            "labels in Y: "
            + ", ".join(f"{n} {plain_text(src)}" for src, n in sorted(report["labels"].items()))
        )
    for placed in report.get("placements", []):
        labels = ", ".join(f"{n} {y}" for y, n in sorted(placed["labels"].items())) or "no labels"
        console.print(
            f"result {placed['result_id']} scored {placed['score']:g} is scene"
            f" {placed['scene_id']} of the database ({labels} to the demos)"
        )


@sessions.command("delete")
@click.argument("session_id", type=int)
@click.option("--yes", is_flag=True, help="Delete without asking.")
@db_option
def delete_session_command(session_id: int, yes: bool, db_path) -> None:
    """Delete a session: its answers, labels, results, and the demos no other session uses.

    Asks first unless --yes.  A `teachbot retrain` afterwards no longer sees any of it.

    \b
    Example:
      teachbot sessions delete 3
      teachbot sessions delete 3 --yes
    """
    from teachbot.teaching import delete_session

    with _open(db_path) as store:
        summary = session_summary(store, session_id)  # InputError when there is none
        what = (
            f"session {session_id} '{summary['relation']}' by {summary['teacher']}"
            f" ({summary['status']}, {summary['answered']} of {summary['queries']} answered)"
        )
        if not yes:
            if not sys.stdin.isatty():
                raise InputError(f"not deleting {what}: confirm with --yes")
            if not click.confirm(f"Delete {what}?", default=False, err=True):
                info("nothing deleted")
                return
        deleted = delete_session(store, session_id)
    info(
        f"deleted {what}: {deleted.queries} queries, {deleted.labels} labels,"
        f" {deleted.results} results, {deleted.demos} scenes of its own (demos, scored placements)"
        + (f", {deleted.metrics} local metric" if deleted.metrics else "")
    )
