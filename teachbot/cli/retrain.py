"""``teachbot retrain``: re-learn the prior metric from every scene and label in the database."""

from __future__ import annotations

import click
from rich.console import Console
from rich.table import Table

from teachbot.cli.common import (
    db_option,
    default_db_path,
    emit_json,
    info,
    json_option,
    seed_option,
)
from teachbot.store import Store
from teachbot.store.retraining import RETRAIN_METHODS
from teachbot.store.retraining import retrain as retrain_prior


@click.command()
@click.option(
    "--method",
    type=click.Choice(RETRAIN_METHODS),
    default="lmnn",
    show_default=True,
    help="Kind of the new prior metric.",
)
@db_option
@seed_option
@json_option
def retrain(method: str, db_path, seed: int, as_json: bool) -> None:
    """Re-learn the prior from the base dataset and every saved session.

    The new prior is stored (older ones are kept); 5-NN success on a held-out 25 % split
    (seeded by --seed; a success is at least 3 of the 5 nearest training scenes similar) is
    reported for the old prior and for the new method fitted on the other 75 %.  The old
    prior may have been trained on the held-out scenes, so its number can be optimistic.

    \b
    Example:
      teachbot retrain
      teachbot retrain --method gb-lmnn --json
    """
    with Store.open(db_path or default_db_path(), progress=info) as store:
        report = retrain_prior(store, method, seed=seed, progress=info)
    if as_json:
        emit_json(report)
        return
    database, grew = report["database"], report["grew"]
    table = Table(title=f"Retrained prior ({method})")
    table.add_column("")
    table.add_column("previous prior", justify="right")
    table.add_column("new prior", justify="right")
    previous, new = report["previous_prior"], report["prior"]
    table.add_row("metric", f"#{previous['id']} {previous['kind']}", f"#{new['id']} {new['kind']}")
    success = report["knn_success"]
    table.add_row("5-NN success (held-out)", f"{success['before']:.1%}", f"{success['after']:.1%}")
    trained = previous["training"] or {}
    table.add_row(
        "trained on (scenes / labels)",
        f"{trained.get('scenes', '?')} / {trained.get('labels', '?')}",
        f"{database['scenes']} / {database['labels']}",
    )
    Console().print(table)
    if grew["scenes"] is not None:
        info(f"the database grew by {grew['scenes']} scenes and {grew['labels']} labels")
