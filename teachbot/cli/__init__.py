"""The ``teachbot`` command.

Each sub-command lives in its own module of this package and is imported only when it is
run, so ``teachbot --help`` stays fast and a command's heavy imports (scikit-learn,
Textual, meshcat) cost nothing to the others.

Exit codes: 0 success, 2 bad input or usage (one line on stderr), 1 anything else.
"""

from __future__ import annotations

import importlib
import os
import sys

import click

from teachbot.errors import InputError

# name -> (module, attribute, one-line help shown by `teachbot --help`)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "teach": ("teachbot.cli.teach", "teach", "Teach a new relation interactively (Textual app)."),
    "sessions": ("teachbot.cli.sessions", "sessions", "Review past teaching sessions."),
    "view": ("teachbot.cli.view", "view", "Show scenes or a saved session in meshcat."),
    "imitate": ("teachbot.cli.imitate", "imitate", "Place two new objects so a relation holds."),
    "retrain": ("teachbot.cli.retrain", "retrain", "Re-learn the prior metric from every session."),
    "db": ("teachbot.cli.db", "db", "Manage the database (import another robot's)."),
    "eval": ("teachbot.cli.evaluate", "evaluate", "Reproduce the paper's experiments."),
    "dataset": ("teachbot.cli.dataset", "dataset", "Generate, import and preview datasets."),
    "describe": ("teachbot.cli.describe", "describe", "Print the relation descriptor of scenes."),
    "models": ("teachbot.cli.models", "models", "List the built-in object models."),
    "scene": ("teachbot.cli.scene", "scene", "Make a scene file by placing an object with keys."),
}


class LazyGroup(click.Group):
    """A group whose commands are imported on first use; missing modules are hidden."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name in COMMANDS if self._available(name)]

    @staticmethod
    def _available(name: str) -> bool:
        return importlib.util.find_spec(COMMANDS[name][0]) is not None

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS or not self._available(name):
            return None
        module, attribute, _ = COMMANDS[name]
        return getattr(importlib.import_module(module), attribute)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][2]) for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="teachbot")
def cli() -> None:
    """Teach a robot spatial relations between objects from a few demonstrations.

    Start with `teachbot teach`: it opens the teaching app on the built-in database
    (created on first use in sessions/teachbot.sqlite, or $TEACHBOT_DB, or --db PATH).
    """


def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the CLI, turning bad input into one line and exit code 2."""
    try:
        cli.main(args=argv, standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(1)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except InputError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:
        if os.environ.get("TEACHBOT_DEBUG"):
            raise
        hint = "(set TEACHBOT_DEBUG=1 for a traceback)"
        click.echo(f"error: {type(exc).__name__}: {exc} {hint}", err=True)
        sys.exit(1)
