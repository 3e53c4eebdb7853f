"""``teachbot eval interactive``: the paper's §7.F experiment (Table II), judged geometrically."""

from __future__ import annotations

import functools

import click

from teachbot.cli.common import emit_json, json_option, run_with_progress, seed_option
from teachbot.errors import InputError


@click.command()
@click.option(
    "--orders",
    type=int,
    default=3,
    show_default=True,
    help="Random demo sets per held-out relation.",
)
@click.option(
    "--metrics",
    "metric_names",
    default=None,
    help="Comma-separated metric kinds [default: the paper's eight].",
)
@seed_option
@json_option
def interactive(orders: int, metric_names: str | None, seed: int, as_json: bool) -> None:
    """The interactive experiment (paper §7.F) with the oracle teacher and a geometric judge.

    For each held-out relation and demo order: five demos, two new objects, the placement
    under each metric (the pose search of `teachbot teach`), scored good 1 / half 0.5 /
    wrong 0 by the dataset's relation check (half: the relation holds but the object is not
    at rest or not tilted like the demos).  Prints the mean, standard error and count per
    metric beside the paper's Table II (people's scores).

    \b
    Example:
      teachbot eval interactive --json
    """
    from teachbot.evaluation.interactive import PAPER_METHODS, InteractiveOptions, run_interactive

    methods = PAPER_METHODS
    if metric_names is not None:
        methods = tuple(dict.fromkeys(n.strip() for n in metric_names.split(",") if n.strip()))
        if not methods:
            raise InputError("--metrics needs at least one metric name")
    options = InteractiveOptions(methods=methods, orders=orders, seed=seed)

    result = run_with_progress("placements", functools.partial(run_interactive, options))
    payload = result.to_json()
    if as_json:
        emit_json(payload)
        return
    print_score_table(
        f"Placements judged by the relation check — {payload['relations']} relations × "
        f"{payload['orders']} orders ({payload['seconds']:.0f} s)",
        payload["methods"],
    )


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
