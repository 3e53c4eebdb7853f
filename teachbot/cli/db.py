"""``teachbot db import``: merge another robot's or teacher's database into this one."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from teachbot.cli.common import db_option, default_db_path, emit_json, info, json_option
from teachbot.store import Store
from teachbot.store.merging import import_database


@click.group()
def db() -> None:
    """Manage the database (`import OTHER.sqlite`)."""


@db.command("import")
@click.argument("other", type=click.Path(dir_okay=False, path_type=Path))
@db_option
@json_option
def import_command(other: Path, db_path, as_json: bool) -> None:
    """Merge the sessions, scenes and labels of OTHER into the database.

    Duplicates (the same scene, session or label) are recognised and not copied; the whole
    merge is one transaction, and OTHER is never modified.  Re-learn the prior afterwards
    with `teachbot retrain`.

    \b
    Example:
      teachbot db import ~/robot2/teachbot.sqlite
    """
    with Store.open(db_path or default_db_path(), progress=info) as store:
        report = import_database(store, other)
    if as_json:
        emit_json(report)
        return
    table = Table(title=f"Imported {other}")
    for column in ("", "imported", "already here"):
        table.add_column(column, justify="right" if column else "left")
    for kind in ("sessions", "scenes", "labels", "metrics"):
        table.add_row(kind, str(report[kind]["imported"]), str(report[kind]["duplicates"]))
    Console().print(table)
    info("run `teachbot retrain` to re-learn the prior from the merged database")
