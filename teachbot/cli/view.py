"""``teachbot view``: show scene files or a saved session in meshcat."""

from __future__ import annotations

import time
from pathlib import Path

import click

from teachbot.cli.common import db_option, default_db_path, info
from teachbot.errors import InputError
from teachbot.geometry import Pose
from teachbot.scene import Placement, Scene, load_scene
from teachbot.viewer import Viewer, open_viewer, parse_zmq_url

MAX_COLUMNS = 6
PING_SECONDS = 1.0
ANSWER_WORDS = {"yes": "yes", "no": "no", "skipped": "skipped", None: "not answered"}


def _scene_caption(scene: Scene) -> str:
    return scene.name if not scene.relation else f"{scene.name}: {scene.relation}"


def session_view(db_path: Path, session_id: int) -> tuple[list[Scene], list[str]]:
    """A saved session's scenes and captions: its demos, its neighbours with the teacher's
    answers, and its latest imitation result (the reference object at the origin)."""
    from teachbot.store import Store

    with Store.open(db_path, create=False) as store:
        row = store.session_row(session_id)
        demos = store.scenes(row["demos"])
        queries = store.queries(session_id)
        neighbours = store.scenes([query["scene_id"] for query in queries])
        results = store.results(session_id)
    scenes = list(demos)
    captions = [f"demo {i} / {len(demos)}" for i in range(1, len(demos) + 1)]
    for position, (query, scene) in enumerate(zip(queries, neighbours, strict=True), start=1):
        scenes.append(scene)
        captions.append(f"neighbour {position} of {len(queries)}: {ANSWER_WORDS[query['answer']]}")
    if results:
        result = results[-1]
        scenes.append(
            Scene(
                name="result",
                reference=Placement(result["reference_model"]),
                object=Placement(result["object_model"], Pose(**result["pose"])),
            )
        )
        score = "not scored" if result["score"] is None else f"score {result['score']:g}"
        captions.append(f"result ({score})")
    if not scenes:
        raise InputError(f"session {session_id} has no demos to show")
    return scenes, captions


def _wait(viewer: Viewer) -> None:
    """Keep the server up until Ctrl-C (or until it stops answering)."""
    try:
        while viewer.ping():
            time.sleep(PING_SECONDS)
    except KeyboardInterrupt:
        info("stopped")
        return
    raise click.ClickException(f"the 3-D view stopped: {viewer.message}")


@click.command()
@click.argument("scenes", nargs=-1, type=click.Path(path_type=Path))
@click.option(
    "--html",
    "html_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the view as one self-contained HTML page and exit.",
)
@click.option(
    "--png",
    "png_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Draw the scenes into a PNG picture (no browser, no display needed) and exit.",
)
@click.option(
    "--meshcat",
    "meshcat_url",
    default=None,
    metavar="URL",
    help="zmq URL of a running meshcat-server (tcp://127.0.0.1:6000) instead of starting one.",
)
@click.option("--session", "session_id", type=int, default=None, help="Replay a saved session.")
@db_option
def view(
    scenes: tuple[Path, ...],
    html_path: Path | None,
    png_path: Path | None,
    meshcat_url: str | None,
    session_id: int | None,
    db_path: Path | None,
) -> None:
    """Show SCENE files (side by side) or a saved session in the browser.

    Reference objects are blue, moving objects red.  Prints the URL to open and keeps the
    view up until Ctrl-C; with --html, writes a snapshot page instead and exits; with
    --png, draws the same scenes into a picture file (the pictures of `teachbot teach`).

    \b
    Examples:
      teachbot view examples/cylinder_on_box.json examples/cup_beside_box.json
      teachbot view --session 3 --html session3.html
      teachbot view examples/cylinder_on_box.json --png out.png
    """
    if scenes and session_id is not None:
        raise InputError("give scene files or --session ID, not both")
    if not scenes and session_id is None:
        raise InputError("nothing to show: give scene files or --session ID")
    if meshcat_url is not None:
        parse_zmq_url(meshcat_url)
    if session_id is not None:
        shown, captions = session_view(db_path or default_db_path(), session_id)
    else:
        shown = [load_scene(path) for path in scenes]
        captions = [_scene_caption(scene) for scene in shown]
        for scene in shown:  # a missing or broken mesh is bad input: report it before starting
            scene.reference_model()
            scene.object_model()

    if png_path is not None:
        if html_path is not None or meshcat_url is not None:
            raise InputError("--png draws a picture without the 3-D view: no --html or --meshcat")
        from teachbot.viewer.picture import write_png

        write_png(shown, png_path, captions, columns=min(len(shown), MAX_COLUMNS))
        info(f"wrote {png_path} ({len(shown)} scene{'s' if len(shown) != 1 else ''})")
        return

    viewer = open_viewer(url=meshcat_url, notify=lambda message: info(f"viewer: {message}"))
    if not viewer.available:
        raise click.ClickException(f"no 3-D view: {viewer.message}")
    try:
        viewer.show_scenes(shown, captions, columns=min(len(shown), MAX_COLUMNS))
        if html_path is not None:
            page = viewer.static_html()
            if not viewer.available:
                raise click.ClickException(f"no 3-D view: {viewer.message}")
            html_path.parent.mkdir(parents=True, exist_ok=True)
            html_path.write_text(page, encoding="utf-8")
            info(f"wrote {html_path} ({len(page) / 1e6:.1f} MB)")
            return
        click.echo(viewer.url)
        info("Open that page in a browser (blue: reference objects, red: moving objects).")
        info("Press Ctrl-C to stop.")
        _wait(viewer)
    finally:
        viewer.close()
