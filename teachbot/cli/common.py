"""Options and output helpers shared by the sub-commands."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from teachbot.descriptor import DEFAULT_PRESET, PRESETS
from teachbot.store.location import Location, is_server_url, parse_location

DEFAULT_DB = Path("sessions") / "teachbot.sqlite"

T = TypeVar("T")


def default_db_path() -> Location:
    """``$TEACHBOT_DB`` if set, else ``sessions/teachbot.sqlite`` under the working folder.

    A PostgreSQL URL gives a `ServerLocation` (it prints without its password).
    """
    return parse_location(os.environ.get("TEACHBOT_DB") or DEFAULT_DB)


class DatabaseType(click.ParamType):
    """A database file path, or a ``postgresql://`` URL (kept out of error messages)."""

    name = "PATH|URL"
    _file = click.Path(dir_okay=False, path_type=Path)

    def convert(self, value, param, ctx) -> Location:
        if isinstance(value, str) and is_server_url(value):
            return parse_location(value)
        return self._file.convert(value, param, ctx)


db_option = click.option(
    "--db",
    "db_path",
    type=DatabaseType(),
    default=None,
    help="Database file, or a PostgreSQL server as postgresql://USER@HOST/DBNAME "
    "[default: $TEACHBOT_DB, else sessions/teachbot.sqlite; created with the built-in prior "
    "on first use].",
)
json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print JSON alone on stdout (messages go to stderr)."
)
MAX_SEED = 2**32 - 1  # numpy's legacy RandomState takes seeds in [0, 2**32)
seed_option = click.option(
    "--seed",
    type=click.IntRange(0, MAX_SEED),
    default=0,
    show_default=True,
    help=f"Random seed (0 to {MAX_SEED}).",
)

PRESET_HELP = (
    "Descriptor: iros2017, the authors' code (39 values); paper-text, the paper's prose;"
    " iros2017-oriented, iros2017 and how the object itself is turned (57 values);"
    " iros2017-extended, that and where it lies over the reference's footprint (60)."
)


def preset_option(help_text: str = PRESET_HELP, default: str | None = DEFAULT_PRESET):
    """``--preset``: a descriptor preset by name (`teachbot.descriptor.PRESETS`)."""
    return click.option(
        "--preset",
        type=click.Choice(sorted(PRESETS)),
        default=default,
        show_default=default is not None,
        help=help_text,
    )


def emit_json(payload: Any) -> None:
    """Write JSON to stdout, nothing else."""
    sys.stdout.write(json.dumps(payload, indent=2) + "\n")
    sys.stdout.flush()


def info(message: str) -> None:
    """A message for the person at the terminal (stderr, so --json output stays clean)."""
    click.echo(message, err=True)


def run_with_progress(unit: str, run: Callable[..., T]) -> T:
    """``run(progress=..., message=...)`` under a bar counting ``unit`` on stderr.

    The bar is drawn on a terminal only; messages are printed above it as plain text (they
    may hold names from files, so no markup is read from them).
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    columns = (TextColumn(unit), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, disable=not console.is_terminal) as bar:
        task = bar.add_task(unit, total=None)
        return run(
            progress=lambda done, total: bar.update(task, completed=done, total=total),
            message=lambda text: bar.console.print(text, markup=False, highlight=False),
        )
