"""``teachbot study`` / ``study report``: the interactive experiment with people (paper §7.F)."""

from __future__ import annotations

import click

from teachbot.cli.common import db_option, default_db_path, emit_json, info, json_option
from teachbot.errors import InputError


def _open(db_path):
    from teachbot.store import Store

    return Store.open(db_path or default_db_path(), progress=info)


def _latest_session(store) -> int:
    rows = store.query("SELECT id FROM sessions WHERE status != 'asking' ORDER BY id DESC LIMIT 1")
    if not rows:
        raise InputError("no teaching session has finished its queries: teach one first")
    return rows[0][0]


def _new_objects(store, session_id: int) -> tuple[str, str]:
    """The objects of the session's latest placement, else the two the app would offer."""
    results = store.results(session_id)
    if results:
        return results[-1]["reference_model"], results[-1]["object_model"]
    from teachbot.teaching import TeachingSession
    from teachbot.tui.backend import TeachBackend

    return TeachBackend(store).default_new_objects(TeachingSession.resume(store, session_id))


@click.group(invoke_without_command=True)
@db_option
@click.option("--session", "session_id", type=int, default=None, help="[default: the latest]")
@click.option("--reference", "reference_spec", default=None, help="Reference model spec.")
@click.option("--object", "object_spec", default=None, help="Object model spec.")
@click.option(
    "--metrics",
    "metric_names",
    default=None,
    help="Comma-separated metric kinds [default: the paper's eight].",
)
@click.option("--teacher", default=None, help="Who scores [default: the session's teacher].")
@click.option("--resume", "study_id", type=int, default=None, help="Resume study ID.")
@click.pass_context
def study(
    ctx: click.Context,
    db_path,
    session_id: int | None,
    reference_spec: str | None,
    object_spec: str | None,
    metric_names: str | None,
    teacher: str | None,
    study_id: int | None,
) -> None:
    """Score, blind and in random order, each metric's placement for a session's demos.

    The placements of the two new objects are computed under every metric first; then a
    screen shows them one at a time without saying which metric made which: g good, h half,
    w wrong, and before that optionally y / n for "could a person have made this?".  Every
    score is saved as it is given; the metrics are named when all are scored.  `teachbot
    study report` averages every saved study per metric (the paper's Table II).

    \b
    Example:
      teachbot study --session 3
      teachbot study report --json
    """
    if ctx.invoked_subcommand is not None:
        return
    from teachbot.geometry import load_model
    from teachbot.metrics import METRIC_NAMES
    from teachbot.study import PAPER_METHODS, Study, plan_placements
    from teachbot.tui.screens.study import StudyApp

    methods = PAPER_METHODS
    if metric_names is not None:
        methods = tuple(dict.fromkeys(n.strip() for n in metric_names.split(",") if n.strip()))
        unknown = [m for m in methods if m not in METRIC_NAMES]
        if unknown or not methods:
            raise InputError(
                f"unknown metric {', '.join(unknown) or '(none)'}"
                f" (known: {', '.join(METRIC_NAMES)})"
            )
    store = _open(db_path)
    try:
        if study_id is not None:
            blind = Study(store, study_id)
            preset = store.session_row(blind.session_id)["preset"]
        else:
            session_id = _latest_session(store) if session_id is None else session_id
            row = store.session_row(session_id)
            defaults = _new_objects(store, session_id)
            reference_spec = reference_spec or defaults[0]
            object_spec = object_spec or defaults[1]
            for spec in (reference_spec, object_spec):
                load_model(spec)  # a bad spec fails here, before minutes of searching
            info(f"placing {object_spec} by {reference_spec} under {len(methods)} metrics")
            placements = plan_placements(
                store, session_id, reference_spec, object_spec, methods, progress=info
            )
            blind = Study.create(
                store,
                session_id,
                reference_spec,
                object_spec,
                placements,
                teacher=teacher or row["teacher"],
            )
            preset = row["preset"]
        StudyApp(blind, preset).run()
    finally:
        store.close()


@study.command("report")
@db_option
@json_option
def report(db_path, as_json: bool) -> None:
    """Mean score, standard error and count per metric over every saved study (Table II)."""
    from teachbot.study import study_report

    with _open(db_path) as store:
        payload = study_report(store)
    if as_json:
        emit_json(payload)
        return
    from teachbot.cli.evaluate_interactive import print_score_table

    print_score_table(
        f"People's scores — {payload['studies']} finished studies", payload["methods"]
    )
    if payload["human"] is not None:
        info(f"judged made by a person: {payload['human']:.0%} of the answered placements")
