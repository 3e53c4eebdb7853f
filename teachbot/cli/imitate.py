"""``teachbot imitate``: demos + two objects → the best collision-free pose."""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import click
import numpy as np

from teachbot.cli.common import (
    PRESET_HELP,
    db_option,
    emit_json,
    info,
    json_option,
    preset_option,
    seed_option,
)
from teachbot.descriptor import DEFAULT_PRESET, Preset, get_preset
from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF, Pose, load_model
from teachbot.imitation import (
    DEFAULT_GRID,
    TILT_TOLERANCE,
    Grid,
    SearchOptionError,
    SearchOptions,
    SearchResult,
    check_inputs,
    search_pose,
)
from teachbot.imitation.contact import scene_contact
from teachbot.scene import Placement, Scene, load_scene, save_scene


def resolve_metric(
    name: str | None, db_path: Path | None, preset: str | None, leaf: float, seed: int
) -> tuple[Any, str, Preset]:
    """The metric to search with, a one-line description of where it came from, and the
    descriptor preset to describe the demos with.

    ``name=None``: the database's prior metric.  A baseline name: that distance.  A learned
    kind: trained on the default synthetic dataset's base scenes.  ``preset=None``: the
    prior's preset with the database's metric, else the default.
    """
    from teachbot import metrics

    if name is None:
        from teachbot.cli.common import default_db_path
        from teachbot.store import Store

        path = db_path or default_db_path()
        with Store.open(path) as store:
            metric_id, metric = store.prior_metric()
            prior_preset = store.metric_info(metric_id).preset
        return metric, f"prior metric #{metric_id} of {path}", get_preset(preset or prior_preset)
    if name not in metrics.METRIC_NAMES:
        raise InputError(f"unknown metric '{name}' (known: {', '.join(metrics.METRIC_NAMES)})")
    chosen = get_preset(preset or DEFAULT_PRESET)
    metric = metrics.make_metric(name)
    if name in _BASELINES:
        return metric, f"{name} distance", chosen
    from teachbot.datasets import default_dataset

    dataset = default_dataset(seed=0)
    base = dataset.base()
    info(f"training {name} on {len(base.scenes)} scenes of the default dataset …")
    metric.fit(base.descriptors(preset=chosen.name, leaf=leaf), base.similarity())
    return metric, f"{name} trained on the default dataset", chosen


_BASELINES = ("euclidean", "kl", "correlation", "chi2", "bhattacharyya", "js")


# Options of `SearchOptions` and the flags that set them (errors name the flag).
_FLAGS = {
    "leaf": "--leaf",
    "rotations": "--rotations",
    "seed": "--seed",
    "top": "--top",
    "upright_yaws": "--upright",
    "tilt_tolerance": "--tilt-tolerance",
    "grid": "--grid-x / --grid-y / --grid-z / --step",
    "preset": "--preset",
}


def _grid(x, y, z, step) -> Grid | None:
    if x is None and y is None and z is None and step is None:
        return None
    return Grid(
        x=tuple(x) if x else DEFAULT_GRID.x,
        y=tuple(y) if y else DEFAULT_GRID.y,
        z=tuple(z) if z else DEFAULT_GRID.z,
        step=step if step is not None else DEFAULT_GRID.step,
    )


def search_options_from_flags(flags: Mapping[str, Any]) -> SearchOptions:
    """The search options of ``teachbot imitate``'s flags: `SearchOptions.placement()` (as
    `teachbot teach` places), or with ``--paper-search`` the paper's search, plus them.

    Raises
    ------
    InputError
        A value out of its range, naming the flag.
    """
    base = SearchOptions.paper() if flags.get("paper_search") else SearchOptions.placement()
    try:
        return base.replace(
            preset=flags["preset"],
            leaf=flags["leaf"],
            grid=_grid(flags["grid_x"], flags["grid_y"], flags["grid_z"], flags["step"]),
            rotations=flags["rotations"],
            seed=flags["seed"],
            top=flags["top"],
            refine=flags["refine"],
            upright_yaws=flags["upright_yaws"],
            require_support=(
                base.require_support or flags["require_support"] or flags["require_stable"]
            ),
            require_stable=base.require_stable or flags["require_stable"],
            match_tilt=base.match_tilt or flags["match_tilt"],
            tilt_tolerance=flags["tilt_tolerance"],
        )
    except SearchOptionError as exc:
        raise InputError(f"{_FLAGS.get(exc.option, exc.option)} {exc.problem}") from None


def check_output_path(path: Path) -> None:
    """Refuse an ``--out`` file that could not be written, before any work is done.

    `save_scene` creates missing folders and replaces the file through a temporary one
    beside it, so the nearest existing folder on the way must be a writable folder.
    """
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"cannot write --out {path}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"cannot write --out {path}: folder {folder} is not writable")


def _run_with_progress(search, as_json: bool) -> SearchResult:
    """Run ``search(progress, cancel)`` with a rich progress bar on stderr."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    cancel = threading.Event()
    columns = (TextColumn("poses"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(
        *columns, console=console, transient=as_json, disable=not console.is_terminal
    ) as bar:
        task = bar.add_task("search", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        try:
            return search(progress, cancel)
        except KeyboardInterrupt:
            cancel.set()
            raise


def _relative_model(spec: str, out: Path) -> str:
    if spec.startswith("builtin:"):
        return spec
    return os.path.relpath(Path(spec).resolve(), out.resolve().parent)


@click.command()
@click.option(
    "--demo",
    "demo_paths",
    multiple=True,
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="A demonstration scene file (repeat for several).",
)
@click.option(
    "--reference",
    "reference_spec",
    required=True,
    help="The reference object: builtin:NAME or a mesh file (placed at the origin).",
)
@click.option(
    "--object",
    "object_spec",
    required=True,
    help="The object to place: builtin:NAME or a mesh file.",
)
@click.option(
    "--metric",
    "metric_name",
    default=None,
    help="lmnn, gb-lmnn, chi2-lmnn (trained on the default dataset) or a baseline "
    "(euclidean, chi2, …) [default: the database's prior metric].",
)
@click.option("--top", type=int, default=5, show_default=True, help="How many poses to print.")
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the best pose as a scene file.",
)
@preset_option(
    PRESET_HELP + " Must match the metric's [default: the prior's with the database's"
    " metric, else iros2017].",
    default=None,
)
@click.option(
    "--leaf",
    type=float,
    default=DEFAULT_LEAF,
    show_default=True,
    help="Voxel leaf (m) of the descriptor clouds.",
)
@click.option(
    "--rotations",
    type=int,
    default=10,
    show_default=True,
    help="Rotations per translation: identity, 90° about x, then seeded random ones.",
)
@click.option("--grid-x", type=(float, float), default=None, help="x range LO HI (m) [-0.2 0.2].")
@click.option("--grid-y", type=(float, float), default=None, help="y range LO HI (m) [-0.2 0.2].")
@click.option("--grid-z", type=(float, float), default=None, help="z range LO HI (m) [0 0.2].")
@click.option(
    "--step",
    type=float,
    default=None,
    help="Grid step (m) [0.02; the default grid grows with large objects].",
)
@click.option("--refine", is_flag=True, help="Refine around the best grid poses on finer grids.")
@click.option(
    "--upright",
    "upright_yaws",
    type=int,
    default=0,
    help="Also search standing and lying rotations at this many yaws on a grid of half "
    "the step [0: off].",
)
@click.option(
    "--require-support",
    is_flag=True,
    help="Settle poses onto the table or the reference; reject floating ones.",
)
@click.option(
    "--require-stable",
    is_flag=True,
    help="Settle poses (as --require-support) and reject those that would tip over.",
)
@click.option(
    "--match-tilt",
    is_flag=True,
    help="Keep only poses that tilt the object as a demo tilted its object (standing, "
    "leaning, lying, upside down; objects modelled upright).",
)
@click.option(
    "--tilt-tolerance",
    type=float,
    default=TILT_TOLERANCE,
    show_default=True,
    help="With --match-tilt: degrees a pose's tilt may differ from the closest demo's.",
)
@click.option(
    "--paper-search",
    is_flag=True,
    help="Search as the paper does (the grid × rotations, collision-free poses by loss), "
    "plus only the flags given, instead of placing as `teachbot teach` does (tilted as the "
    "demos, at rest or leaning, touching what the demos touched, settled and stable).",
)
@db_option
@seed_option
@json_option
def imitate(
    demo_paths: tuple[Path, ...],
    reference_spec: str,
    object_spec: str,
    metric_name: str | None,
    top: int,
    out: Path | None,
    preset: str,
    leaf: float,
    rotations: int,
    grid_x,
    grid_y,
    grid_z,
    step,
    refine: bool,
    upright_yaws: int,
    require_support: bool,
    require_stable: bool,
    match_tilt: bool,
    tilt_tolerance: float,
    paper_search: bool,
    db_path: Path | None,
    seed: int,
    as_json: bool,
) -> None:
    """Place the OBJECT next to the REFERENCE so that the demonstrated relation holds.

    Searches a grid of the object's poses (the reference fixed at the origin, upright),
    ranks them by the metric distance to the closest demo (paper eq. 2) and prints the
    best collision-free ones.  By default it places as `teachbot teach` does: tilted as
    the demos held their objects, also at rest on what is under them and leaning on the
    reference, touching what the demos' objects touched, settled and stable;
    --paper-search searches as the paper does (plus only the flags given).

    \b
    Example:
      teachbot imitate --demo demo1.json --demo demo2.json \\
          --reference builtin:bowl --object builtin:cylinder --top 3 --out placed.json
    """
    # The search flags (--top … --tilt-tolerance, --seed) become options in one place.
    flags = dict(click.get_current_context().params)
    options = search_options_from_flags({**flags, "preset": flags["preset"] or DEFAULT_PRESET})
    if out is not None:
        check_output_path(out)
    reference_model = load_model(reference_spec)
    object_model = load_model(object_spec)
    demos = [load_scene(path) for path in demo_paths]
    tilts = [scene.object_tilt() for scene in demos] if options.match_tilt else None
    contacts = [scene_contact(scene) for scene in demos] if options.match_contact else None
    options.estimate(reference_model, object_model, tilts, contacts).check()
    # only now: it may open (even build) the database, or train a metric
    metric, origin, preset_obj = resolve_metric(metric_name, db_path, flags["preset"], leaf, seed)
    options = options.replace(preset=preset_obj.name)
    descriptors = np.stack([scene.descriptor(preset_obj, leaf) for scene in demos])
    check_inputs(descriptors, metric, preset_obj)  # a preset mismatch fails before any output
    info(f"metric: {origin}")

    def search(progress, cancel) -> SearchResult:
        return search_pose(
            descriptors,
            metric,
            reference_model,
            object_model,
            options,
            demo_tilts=tilts,
            demo_contacts=contacts,
            progress=progress,
            cancel=cancel,
        )

    result = _run_with_progress(search, as_json)
    if out is not None and result.poses:
        _write_scene(result, demos, reference_spec, object_spec, out)
    _report(result, out, as_json)


def _write_scene(
    result: SearchResult, demos: list[Scene], reference_spec: str, object_spec: str, out: Path
) -> None:
    """The best pose as a scene file (mesh paths relative to it)."""
    relations = {scene.relation for scene in demos}
    scene = Scene(
        name=out.stem,
        reference=Placement(_relative_model(reference_spec, out), Pose()),
        object=Placement(_relative_model(object_spec, out), result.poses[0].pose),
        relation=relations.pop() if len(relations) == 1 else None,
        source="teachbot imitate",
    )
    save_scene(scene, out)


def _report(result: SearchResult, out: Path | None, as_json: bool) -> None:
    """Print the poses found (a table or JSON); exit 1 when there are none."""
    if as_json:
        emit_json(result.to_json())
    else:
        _print_table(result)
        if out is not None and result.poses:
            info(f"wrote {out}")
    if result.poses and not result.matched:
        info(
            "no pose rests as the demos' objects did (touching, covering, hanging over): "
            "these are the closest others"
        )
    if not result.poses:
        info(
            "no collision-free pose found on this grid "
            "(try --refine, a larger grid or more rotations)"
        )
        sys.exit(1)


def _print_table(result: SearchResult) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{result.evaluated:,} poses in {result.seconds:.2f} s")
    for column in ("#", "translation (m)", "rotation [w, x, y, z]", "loss"):
        table.add_column(column, justify="right" if column in ("#", "loss") else "left")
    for rank, candidate in enumerate(result.poses, 1):
        t = ", ".join(f"{v:+.3f}" for v in candidate.pose.translation)
        q = ", ".join(f"{v:+.3f}" for v in candidate.pose.rotation)
        table.add_row(str(rank), f"[{t}]", f"[{q}]", f"{candidate.loss:.4f}")
    Console().print(table)
