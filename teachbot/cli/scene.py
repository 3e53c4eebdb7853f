"""``teachbot scene new``: make a scene file by placing an object with keys."""

from __future__ import annotations

from pathlib import Path

import click

from teachbot.cli.common import info
from teachbot.errors import InputError


def model_spec(text: str) -> str:
    """A model as typed: a built-in name (with or without ``builtin:``) or a mesh file."""
    from teachbot.geometry import BUILTIN_PREFIX, builtin_names

    text = text.strip()
    if text.startswith(BUILTIN_PREFIX):
        return text
    if text in builtin_names():
        return f"{BUILTIN_PREFIX}{text}"
    path = Path(text).expanduser()
    if not path.is_file():
        raise InputError(
            f"no built-in model or mesh file {text!r} (`teachbot models` lists the built-in ones)"
        )
    return str(path.resolve())


@click.group()
def scene() -> None:
    """Make scene files (`new`)."""


@scene.command("new")
@click.argument("out", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--reference", required=True, help="The reference object: a built-in name or a mesh file."
)
@click.option(
    "--object", "object_", required=True, help="The object placed by it: built-in or mesh."
)
@click.option("--relation", default=None, help="The relation the scene shows (saved in the file).")
@click.option("--no-viewer", is_flag=True, help="No 3-D view; the picture in the terminal only.")
@click.option("--force", is_flag=True, help="Replace OUT if it exists.")
def new(
    out: Path, reference: str, object_: str, relation: str | None, no_viewer: bool, force: bool
) -> None:
    """Place an object by a reference with keys and save the scene as OUT (JSON).

    The object starts on the table beside the reference.  Arrows move it, + / - raise and
    lower it, d drops it straight down onto the reference (or the table), t turns it, o
    tips it over (standing → lying → upside down), [ and ] change the step; s saves.  The
    picture in the terminal and the 3-D view follow every key.

    \b
    Examples:
      teachbot scene new mug_on_box.json --reference cereal_box --object mug --relation "on top"
      teachbot scene new demo.json --reference my_shelf.obj --object builtin:glass
    """
    from teachbot.cli.teach import require_terminal

    require_terminal()
    if out.exists() and not force:
        raise InputError(f"{out} exists: give --force to replace it")
    from teachbot.scene_draft import SceneDraft

    draft = SceneDraft(
        model_spec(reference),
        model_spec(object_),
        relation=(relation or "").strip() or None,
        name=out.stem,
    )
    from teachbot.tui.scene_editor import SceneEditorApp
    from teachbot.viewer import open_viewer

    viewer = open_viewer(enabled=not no_viewer)
    if not no_viewer and viewer.url:
        info(f"3-D view: open {viewer.url} in a browser")
    app = SceneEditorApp(draft, out, viewer, force=force)
    try:
        app.run()
    finally:
        viewer.close()
    info(f"saved {out}" if app.saved else "nothing saved")
