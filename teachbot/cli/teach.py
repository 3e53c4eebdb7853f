"""``teachbot teach``: the Textual teaching app."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from teachbot.cli.common import db_option, default_db_path, info
from teachbot.errors import InputError


def open_store_with_progress(path: Path):
    """Open the database; on first use build it, showing progress on stderr meanwhile.

    The build of the default database takes a minute or more, so a live status line (with
    the elapsed time) tells the teacher what is happening instead of a frozen terminal.
    """
    from teachbot.store import Store

    if path.exists():
        return Store.open(path, create=False)
    from rich.console import Console
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    ) as progress:
        task = progress.add_task(f"creating the built-in database {path}", total=None)
        store = Store.open(
            path, create=True, progress=lambda message: progress.update(task, description=message)
        )
        progress.update(task, description=f"built-in database ready: {path}", total=1, completed=1)
    return store


def require_terminal() -> None:
    """The app needs a terminal to read keys from and to draw on (Textual draws on stderr).

    Raises
    ------
    InputError
        When stdin or stderr is not a terminal (a pipe, a file, a CI job).
    """
    if not sys.stdin.isatty():
        raise InputError(
            "teachbot teach needs a terminal to read keys from (stdin is not a TTY);"
            " for scripts use `teachbot imitate`"
        )
    if not sys.stderr.isatty():
        raise InputError(
            "teachbot teach draws on stderr, which is redirected: keep stderr on the"
            " terminal (see `teachbot teach --help` to keep a log)"
        )


def load_demo_files(paths: tuple[Path, ...]):
    """The scenes given with ``--demos`` (files or folders of ``.json`` files).

    Each path is one argument, spaces and all (they used to be joined and split again).
    """
    from teachbot.scene import load_scene_paths

    return load_scene_paths(paths)


@click.command()
@db_option
@click.option(
    "--demos",
    "demo_paths",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Demo scene files or folders (repeat the option, or list files after it); "
    "the app then opens on the first query.",
)
@click.option("--relation", default=None, help="Name of the relation being taught.")
@click.option("--teacher", default=None, help="Your name [default: your login name].")
@click.option("--no-viewer", is_flag=True, help="No 3-D view; scenes are summarised as text.")
@click.option("--resume", is_flag=True, help="Resume the latest unfinished session.")
@click.option("--review", is_flag=True, help="Open on the review of past sessions.")
@click.option(
    "--meshcat",
    "meshcat_url",
    default=None,
    metavar="URL",
    help="Use a running meshcat server (its zmq URL) instead of starting one.",
)
@click.option(
    "--paper-search",
    is_flag=True,
    help="Place objects with the paper's pose search alone: no matching of the demos' "
    "tilts, no settling or stability check.",
)
@click.argument("more_demos", nargs=-1, type=click.Path(path_type=Path), required=False)
def teach(
    db_path: Path | None,
    demo_paths: tuple[Path, ...],
    relation: str | None,
    teacher: str | None,
    no_viewer: bool,
    resume: bool,
    review: bool,
    meshcat_url: str | None,
    paper_search: bool,
    more_demos: tuple[Path, ...],
) -> None:
    """Teach the robot a new spatial relation from a few demonstrations.

    Pick built-in demos or load scene files, answer whether each neighbour the robot finds
    shows the same relation (y / n), see whether it keeps its prior metric or learns a local
    one, let it place two new objects, score the result and save.  Quitting mid-session
    keeps every answer: the start screen (or --resume) continues it.  The placement keeps
    the object tilted as the demos held theirs and at rest (settled, not tipping over);
    --paper-search turns that off.  The app draws on the terminal through stderr, so
    stderr must stay on the terminal; to keep a log, record the session instead, e.g.
    `script -c "teachbot teach" teach.log`.  Pictures of the scenes use the terminal's
    graphics (Kitty, Sixel) or coloured half blocks; TEACHBOT_PICTURES=blocks forces half
    blocks, TEACHBOT_PICTURES=off turns them off.

    \b
    Examples:
      teachbot teach
      teachbot teach --demos examples/cylinder_on_box.json --relation "on top"
      teachbot teach --no-viewer --review
    """
    if more_demos and not demo_paths:
        raise InputError("scene files go after --demos, e.g. --demos A.json B.json")
    demos = load_demo_files(demo_paths + more_demos) if demo_paths else None
    if resume and demos:
        raise InputError("--resume continues a stored session; it takes no --demos")
    if review and (demos or resume):
        raise InputError("--review opens on past sessions; it takes no --demos or --resume")
    require_terminal()
    path = db_path or default_db_path()
    info(f"teachbot teach: opening {path}…")
    store = open_store_with_progress(path)

    from teachbot.imitation import SearchOptions
    from teachbot.tui import TeachApp, TeachBackend, TeachOptions
    from teachbot.viewer import open_viewer

    viewer = open_viewer(enabled=not no_viewer, url=meshcat_url)
    if not no_viewer and viewer.url:
        info(f"3-D view: open {viewer.url} in a browser")
    elif not no_viewer and getattr(viewer, "message", None):
        info(f"no 3-D view: {viewer.message}")
    options = TeachOptions(
        demos=demos,
        relation=relation,
        teacher=teacher,
        resume=resume,
        review=review,
        # As the demos held their objects and at rest, unless --paper-search (README,
        # "Placing new objects").
        search_options=SearchOptions.paper() if paper_search else SearchOptions.placement(),
    )
    app = TeachApp(TeachBackend(store), viewer, options)
    try:
        app.run()
    finally:
        viewer.close()
        store.close()
    hint = app.resume_hint()
    if hint:
        info(hint)
