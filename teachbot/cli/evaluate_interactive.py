"""``teachbot eval interactive``: the paper's §7.F experiment (Table II), judged geometrically."""

from __future__ import annotations

import functools

import click

from teachbot.cli.common import (
    emit_json,
    json_option,
    preset_option,
    run_with_progress,
    seed_option,
)
from teachbot.errors import InputError


@click.command()
@click.option(
    "--orders",
    type=int,
    default=10,
    show_default=True,
    help="Random orders (demos and a left-out scene) per held-out relation.",
)
@click.option("--demos", type=int, default=3, show_default=True, help="Demonstrations per session.")
@click.option(
    "--metrics",
    "metric_names",
    default=None,
    help="Comma-separated metric kinds [default: the paper's eight].",
)
@click.option(
    "--relations",
    "relation_names",
    default=None,
    help="Comma-separated held-out relations [default: all five].",
)
@click.option(
    "--objects",
    type=click.Choice(["left-out", "reserved"]),
    default="left-out",
    show_default=True,
    help="Place the objects of a left-out scene of the relation (its reference lying or"
    " leaning as there), or its reserved pair (upright).",
)
@click.option(
    "--search",
    type=click.Choice(["placement", "resting", "paper"]),
    default="placement",
    show_default=True,
    help="placement: teachbot teach's search (the demos' tilts, at rest and leaning, touching "
    "as the demos did, settled, stable); resting: "
    "every resting orientation, the metric chooses; paper: the paper's grid × 10 "
    "rotations, collision-free.",
)
@click.option(
    "--grid-step", type=float, default=None, help="Search grid step (m) [default: 0.02, grown]."
)
@click.option("--workers", type=int, default=2, show_default=True, help="Processes over the jobs.")
@preset_option()
@seed_option
@json_option
def interactive(
    orders: int,
    demos: int,
    metric_names: str | None,
    relation_names: str | None,
    objects: str,
    search: str,
    grid_step: float | None,
    workers: int,
    preset: str,
    seed: int,
    as_json: bool,
) -> None:
    """The interactive experiment (paper §7.F) with the oracle teacher and a geometric judge.

    For each held-out relation and order: three demos, and a teaching session per metric
    (the oracle answers the neighbour queries; the session keeps the prior or learns a local
    metric); each metric places the objects of a left-out scene of the relation, its
    reference lying or leaning as in that scene (one search, ranked by every metric),
    scored good 1 / half 0.5 / wrong 0 by the dataset's relation check (half: the relation
    holds but the object is not at rest or not tilted like the demos).  Prints the mean,
    standard error and count per metric beside the paper's Table II (people's scores).

    \b
    Example:
      teachbot eval interactive --json
    """
    from teachbot.evaluation.interactive import PAPER_METHODS, InteractiveOptions, run_interactive

    options = InteractiveOptions(
        methods=_names(metric_names, "--metrics") or PAPER_METHODS,
        orders=orders,
        demos=demos,
        seed=seed,
        grid_step=grid_step,
        preset=preset,
        relations=_names(relation_names, "--relations"),
        workers=workers,
        objects=objects,
        search=search,
    )
    result = run_with_progress("orders", functools.partial(run_interactive, options))
    payload = result.to_json()
    if as_json:
        emit_json(payload)
        return
    print_score_table(
        f"Placements judged by the relation check — {payload['relations']} relations × "
        f"{payload['orders']} orders ({payload['seconds']:.0f} s)",
        payload["methods"],
    )


def _names(text: str | None, option: str) -> tuple[str, ...] | None:
    """A comma-separated list as a tuple (None when not given)."""
    if text is None:
        return None
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise InputError(f"{option} needs at least one name")
    return names


def print_score_table(title: str, rows: list[dict]) -> None:
    """A Table II: metric, mean ± standard error, count, and the paper's figure."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for column in ("metric", "mean ± sem", "n", "paper (people)"):
        table.add_column(column, justify="left" if column == "metric" else "right")
    for row in rows:
        mean = "—" if row["mean"] is None else f"{row['mean']:.2f} ± {row['sem']:.2f}"
        paper = row.get("paper")
        table.add_row(row["name"], mean, str(row["n"]), "—" if paper is None else f"{paper:.2f}")
    Console().print(table)
