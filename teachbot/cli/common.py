"""Options and output helpers shared by the sub-commands."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import click

from teachbot.store.location import Location, is_server_url, parse_location

DEFAULT_DB = Path("sessions") / "teachbot.sqlite"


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
seed_option = click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")


def emit_json(payload: Any) -> None:
    """Write JSON to stdout, nothing else."""
    sys.stdout.write(json.dumps(payload, indent=2) + "\n")
    sys.stdout.flush()


def info(message: str) -> None:
    """A message for the person at the terminal (stderr, so --json output stays clean)."""
    click.echo(message, err=True)
