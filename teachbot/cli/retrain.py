"""``teachbot retrain``: re-learn the prior metric from every scene and label in the database."""

from __future__ import annotations

import click
from rich.console import Console
from rich.table import Table

from teachbot.cli.common import (
    PRESET_HELP,
    db_option,
    default_db_path,
    emit_json,
    info,
    json_option,
    preset_option,
    seed_option,
)
from teachbot.placements import weigh_placements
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
@click.option(
    "--force",
    is_flag=True,
    help="Make the new metric the prior even if it scores worse than the current one.",
)
@preset_option(
    PRESET_HELP + " [default: the current prior's; later sessions use the prior's].",
    default=None,
)
@db_option
@seed_option
@json_option
def retrain(
    method: str, force: bool, preset: str | None, db_path, seed: int, as_json: bool
) -> None:
    """Re-learn the prior from everything labelled: the base dataset and every finished session.

    The labelled scenes are split 75 / 25 (seeded by --seed).  The new metric is fitted
    on the 75 %; it and the current prior are scored by 5-NN success on the 25 % (a
    success: at least 3 of the 5 nearest training scenes similar).  The new metric becomes
    the prior only if it scores higher (or with --force), and is then fitted again on
    every labelled scene; older priors are kept.  The
    current prior may have been trained on the held-out scenes, so its figure can be
    optimistic.  In the fit, the labels of a scored placement weigh 30 times a dataset
    label or an answer (the robot's own decision, judged by the teacher).  With --preset
    the new metric learns on another descriptor of the same scenes (each metric is scored
    on its own); sessions started after it is kept describe their demos that way.

    \b
    Example:
      teachbot retrain
      teachbot retrain --method gb-lmnn --json
      teachbot retrain --force
      teachbot retrain --preset iros2017-oriented
    """
    with Store.open(db_path or default_db_path(), progress=info) as store:
        report = retrain_prior(
            store,
            method,
            seed=seed,
            force=force,
            progress=info,
            weigh=weigh_placements,
            preset=preset,
        )
    if as_json:
        emit_json(report)
        return
    trained, grew = report["trained_on"], report["grew"]
    table = Table(title=f"Retraining the prior ({method}): kept the {report['kept']} one")
    table.add_column("")
    table.add_column("current prior", justify="right")
    table.add_column("new metric", justify="right")
    previous = report["previous_prior"]
    new = f"#{report['prior']['id']}" if report["kept"] == "new" else "(not stored)"
    table.add_row("metric", f"#{previous['id']} {previous['kind']}", f"{new} {method}")
    table.add_row("descriptor", previous["preset"], preset or previous["preset"])
    success = report["knn_success"]
    table.add_row("5-NN success (held-out)", f"{success['before']:.1%}", f"{success['after']:.1%}")
    earlier = previous["training"] or {}
    table.add_row(
        "trained on (scenes / labels)",
        f"{earlier.get('scenes', '?')} / {earlier.get('labels', '?')}",
        f"{trained['scenes']} / {trained['labels']}",
    )
    Console().print(table)
    info(
        f"the new metric was trained on {trained['scenes']} scenes: {trained['grouped_scenes']}"
        f" in {trained['groups']} relation groups and {trained['pairs']} labelled pairs"
    )
    if grew["scenes"] is not None:
        info(f"that is {grew['scenes']} scenes and {grew['labels']} labels more than before")
