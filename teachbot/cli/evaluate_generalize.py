"""``teachbot eval generalize``: the paper's §7.E experiment (new relations, new objects)."""

from __future__ import annotations

import functools
from pathlib import Path

import click

from teachbot.cli.common import (
    emit_json,
    info,
    json_option,
    preset_option,
    run_with_progress,
    seed_option,
)
from teachbot.errors import InputError

_DEFAULT_METRICS = "euclidean,lmnn,gb-lmnn,chi2-lmnn"


def _metric_list(text: str) -> list[str]:
    from teachbot.metrics import METRIC_NAMES

    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise InputError("--metrics needs at least one metric name")
    unknown = [name for name in names if name not in METRIC_NAMES]
    if unknown:
        raise InputError(f"unknown metric {', '.join(unknown)} (known: {', '.join(METRIC_NAMES)})")
    return list(dict.fromkeys(names))


@click.command()
@click.option(
    "--orders",
    type=click.IntRange(1, 10_000),
    default=50,
    show_default=True,
    help="Random orders of the demos to average over (fewer: faster, noisier).",
)
@click.option(
    "--metrics",
    "metric_names",
    default=None,
    help=f"Comma-separated metric kinds to compare [default: {_DEFAULT_METRICS}; with"
    " --feedback: the default prior's kind].",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the mAP curve (PNG, SVG or PDF).",
)
@click.option(
    "--workers",
    type=click.IntRange(1, 256),
    default=None,
    help="Processes [default: all cores].",
)
@click.option(
    "--full-retrain",
    is_flag=True,
    help="Re-learn each prior from scratch (slow) instead of warm-started with a small budget.",
)
@click.option(
    "--feedback",
    is_flag=True,
    help="Also run each metric with the oracle scoring every session's best candidate"
    " (good when the relation check holds, else wrong); both curves, same orders.",
)
@click.option(
    "--loss",
    type=click.Choice(["min", "mean"]),
    default=None,
    help="How a candidate's distances to the session's demos rank it: min (paper eq. 2) or"
    " mean [default: the experiment's, see the README].",
)
@preset_option()
@seed_option
@json_option
def generalize(
    orders: int,
    metric_names: str | None,
    plot: Path | None,
    workers: int | None,
    full_retrain: bool,
    feedback: bool,
    loss: str | None,
    preset: str,
    seed: int,
    as_json: bool,
) -> None:
    """Generalize five new relations to new objects (paper §7.E).

    For each held-out relation: five demos at a time, oracle answers to the neighbour
    queries, a local metric when ε_NN < 0.77 (the prior refined on the queried scenes, as
    in `teachbot teach`), and the mean average precision of ranking 75 candidate poses
    between two new objects; the demos then join the database and the prior is re-learned,
    six times up to 30 demos.  Averaged over random orders and relations.  --orders 5 takes
    about a minute on two cores, the default 50 about ten.

    \b
    Example:
      teachbot eval generalize --orders 5 --plot generalize.png
    """
    from teachbot.evaluation.generalize import (
        DEFAULT_LOSS,
        GeneralizeOptions,
        plot_generalize,
        run_generalize,
    )

    if metric_names is None:
        from teachbot.store.building import PRIOR_KIND

        metric_names = PRIOR_KIND if feedback else _DEFAULT_METRICS
    options = GeneralizeOptions(
        metrics=_metric_list(metric_names),
        orders=orders,
        seed=seed,
        workers=workers,
        fast_retrain=not full_retrain,
        feedback=feedback,
        loss=loss or DEFAULT_LOSS,
        preset=preset,
    )
    if plot is not None and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise InputError(f"--plot must end in .png, .svg or .pdf, got {plot.name}")

    result = run_with_progress("runs", functools.partial(run_generalize, options))
    payload = result.to_json()
    if plot is not None:
        plot_generalize(result, plot)
        info(f"wrote {plot}")
    if as_json:
        emit_json(payload)
        return
    _print_table(payload)


def _print_table(payload: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=f"mAP of ranking 75 candidates — {payload['orders']} orders × "
        f"{len(payload['relations'])} relations, {payload['preset']} descriptor"
        f" ({payload['seconds']:.0f} s)"
    )
    table.add_column("metric")
    for count in payload["demos"]:
        table.add_column(f"{count} demos", justify="right")
    for data in payload["metrics"].values():
        cells = [f"{m:.3f} ± {e:.3f}" for m, e in zip(data["map"], data["stderr"], strict=True)]
        table.add_row(data["name"], *cells)
    Console().print(table)
    for kind, gain in payload.get("feedback_gain", {}).items():
        steps = ", ".join(f"{g:+.3f}" for g in gain)
        click.echo(f"  {kind}: mAP with feedback minus without, per step: {steps}", err=True)
    for relation, (reference, obj) in payload["objects"].items():
        click.echo(f"  {relation}: {reference} + {obj}", err=True)
