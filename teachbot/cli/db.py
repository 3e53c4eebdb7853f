"""``teachbot db``: import another robot's database, export a copy, digest the content."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from teachbot.cli.common import db_option, default_db_path, emit_json, info, json_option
from teachbot.store import Store
from teachbot.store.copying import content_digest, copy_database, open_file_read_only
from teachbot.store.merging import import_database

KINDS = ("sessions", "scenes", "labels", "metrics")


@click.group()
def db() -> None:
    """Manage the database (`import OTHER.sqlite`, `export OUT.sqlite`, `digest`)."""


@db.command("import")
@click.argument("other", type=click.Path(dir_okay=False, path_type=Path))
@db_option
@json_option
def import_command(other: Path, db_path, as_json: bool) -> None:
    """Merge the sessions, scenes and labels of OTHER into the database.

    Duplicates (the same scene, session or label) are recognised and not copied; the whole
    merge is one transaction, and OTHER is never modified.  Re-learn the prior afterwards
    with `teachbot retrain`.

    Into a database that does not exist yet (a missing file, an empty PostgreSQL database)
    OTHER is copied whole instead, prior metric included: this moves a robot's SQLite
    knowledge base onto a lab server.

    \b
    Examples:
      teachbot db import ~/robot2/teachbot.sqlite
      teachbot db import sessions/teachbot.sqlite --db postgresql://robot@labserver/teachbot
    """
    location = db_path or default_db_path()
    if not location.exists():
        with open_file_read_only(other) as source:
            counts = copy_database(source, location)
        report = {kind: {"imported": counts[kind], "duplicates": 0} for kind in KINDS} | {
            "copied": True,
            "rows": counts,
            "source": str(other),
            "database": str(location),
        }
        if as_json:
            emit_json(report)
            return
        _print_counts(report, f"Copied {other} into the new database {location}")
        return
    with Store.open(location, progress=info) as store:
        report = import_database(store, other)
    if as_json:
        emit_json(report)
        return
    _print_counts(report, f"Imported {other}")
    info("run `teachbot retrain` to re-learn the prior from the merged database")


def _print_counts(report, title: str) -> None:
    table = Table(title=title)
    for column in ("", "imported", "already here"):
        table.add_column(column, justify="right" if column else "left")
    for kind in KINDS:
        table.add_row(kind, str(report[kind]["imported"]), str(report[kind]["duplicates"]))
    Console().print(table)


@db.command("export")
@click.argument("out", type=click.Path(dir_okay=False, path_type=Path))
@db_option
@json_option
def export_command(out: Path, db_path, as_json: bool) -> None:
    """Copy the whole database into a new SQLite file OUT (which must not exist).

    A consistent snapshot, taken while others may be teaching: every scene, label,
    session, answer, result and metric with its id, so OUT works as `--db` on its own
    (a backup of a lab server, or a knowledge base to take to a robot without network).

    \b
    Example:
      teachbot db export backup.sqlite --db postgresql://robot@labserver/teachbot
    """
    location = db_path or default_db_path()
    with Store.open(location, create=False) as store:
        counts = copy_database(store, out)
    if as_json:
        emit_json({"database": str(location), "out": str(out), "rows": counts})
        return
    info(f"exported {location} to {out}: " + ", ".join(f"{counts[k]} {k}" for k in KINDS))


@db.command("digest")
@db_option
@json_option
def digest_command(db_path, as_json: bool) -> None:
    """Print the rows and a SHA-256 of each table's content (equal digests: equal content).

    Compares a knowledge base with its copy, e.g. a file before `db import` into a server
    and the file `db export` made from the server.
    """
    location = db_path or default_db_path()
    with Store.open(location, create=False) as store:
        digest = content_digest(store)
    if as_json:
        emit_json({"database": str(location), **digest})
        return
    for table, entry in digest["tables"].items():
        click.echo(f"{table:12} {entry['rows']:>10}  {entry['sha256']}")
    click.echo(f"{'all':12} {'':>10}  {digest['sha256']}")
