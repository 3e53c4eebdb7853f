"""``teachbot dataset``: generate the synthetic dataset, import the Freiburg one, preview either."""

from __future__ import annotations

import time
from pathlib import Path

import click

from teachbot.cli.common import emit_json, info, json_option, seed_option
from teachbot.errors import InputError


def _progress_bar(description: str):
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn(description),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
    )


def _summary(dataset, seconds: float) -> dict:
    from teachbot.datasets.objects import model_family

    models = {p.model for s in dataset.scenes for p in (s.reference, s.object)}
    return {
        "scenes": len(dataset),
        "base_scenes": len(dataset) - sum(dataset.held_out),
        "relations": dataset.counts(held_out=False),
        "held_out": dataset.counts(held_out=True),
        "objects": len(models),
        "object_families": len({model_family(m) for m in models}),
        "splits": len(dataset.splits),
        "seconds": round(seconds, 2),
    }


def _report(summary: dict, out: Path | None, as_json: bool) -> None:
    if as_json:
        emit_json(summary)
        return
    where = f" in {out}" if out is not None else ""
    info(
        f"{summary['scenes']} scenes ({summary['base_scenes']} base, "
        f"{summary['scenes'] - summary['base_scenes']} held out) with {summary['objects']} "
        f"objects of {summary['object_families']} families, {summary['splits']} splits{where} "
        f"({summary['seconds']:.1f} s)"
    )
    for title, counts in (
        ("base relations", summary["relations"]),
        ("held out", summary["held_out"]),
    ):
        if counts:
            info(f"  {title}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


@click.group()
def dataset() -> None:
    """Generate, import and preview spatial-relation datasets.

    \b
    Layout of a dataset folder (the Freiburg dataset's, in teachbot form):
      scenes/NAME.json           teachbot scene files
      labels.tsv                 scene<TAB>relation<TAB>held_out
      cross_validation_splits/   split{1..15}_{train,test}.txt
    """


@dataset.command()
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Folder to write the dataset to (replaced if it holds a dataset).",
)
@seed_option
@click.option(
    "--scenes",
    type=click.IntRange(1, 100_000),
    default=546,
    show_default=True,
    help="Scenes of the six base relations (spread evenly).",
)
@click.option(
    "--held-out",
    "held_out",
    type=click.IntRange(0, 10_000),
    default=30,
    show_default=True,
    help="Scenes of each of the five held-out relations.",
)
@json_option
def generate(out: Path, seed: int, scenes: int, held_out: int, as_json: bool) -> None:
    """Generate the synthetic household spatial-relations dataset.

    \b
    Example:
      teachbot dataset generate --out data/synthetic --seed 0 --json
    """
    from teachbot.datasets.layout import write_dataset
    from teachbot.datasets.relations import BASE_RELATIONS
    from teachbot.datasets.synthetic import generate_dataset

    if scenes < len(BASE_RELATIONS):
        raise InputError(f"--scenes must be at least {len(BASE_RELATIONS)}, got {scenes}")
    if held_out < 0:
        raise InputError(f"--held-out must not be negative, got {held_out}")
    started = time.perf_counter()
    with _progress_bar("generating scenes") as bar:
        task = bar.add_task("generate", total=scenes + 5 * held_out)
        result = generate_dataset(
            seed=seed,
            scenes=scenes,
            held_out_per_relation=held_out,
            progress=lambda done, total: bar.update(task, completed=done, total=total),
        )
    write_dataset(result, out)
    _report(_summary(result, time.perf_counter() - started), out, as_json)


@dataset.command("import-freiburg")
@click.argument("directory", type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--poses",
    "poses",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="The pose file, either format (default: DIRECTORY/scenes.txt, else the one *.txt "
    "there in the authors' format).",
)
@click.option(
    "--labels",
    "labels",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="The label file, NAME<TAB>label lines (default: DIRECTORY/labels.tsv, else the one "
    "*.tsv or *.txt there of such lines).",
)
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Also write the imported dataset to this folder in teachbot's layout.",
)
@json_option
def import_freiburg_command(
    directory: Path, poses: Path | None, labels: Path | None, out: Path | None, as_json: bool
) -> None:
    """Import the Freiburg Spatial Relations dataset from DIRECTORY.

    \b
    DIRECTORY holds:
      objects/NAME.{obj,ply,stl,pcd}   the object models (metres; PCD = point cloud)
      a pose file, one scene a line, in one of two formats:
        the authors' (no header)   NAME: x, y, z; w, x, y, z ;[w, x, y, z ;]
        scenes.txt (a header)      name;x,y,z;w,x,y,z;base w,x,y,z
      labels.tsv                       scene<TAB>label (header optional)
      cross_validation_splits/         split{i}_train.txt, split{i}_test.txt (optional)
    NAME is REFERENCE_OBJECT_INDEX; the translation and rotation place the object, the
    optional base rotation turns the reference into the gravity frame. A PCD model's mesh
    (for collision checks and placement) is the convex hull of its points. See
    `teachbot.datasets.freiburg` for the details.

    \b
    Example:
      teachbot dataset import-freiburg data/freiburg --poses poses.txt --out data/fr --json
    """
    from teachbot.datasets.freiburg import read_freiburg
    from teachbot.datasets.layout import write_dataset

    started = time.perf_counter()
    result = read_freiburg(directory, poses=poses, labels=labels)
    if out is not None:
        write_dataset(result.dataset, out)
    summary = _summary(result.dataset, time.perf_counter() - started)
    summary.update(
        poses=str(result.poses),
        pose_format=result.pose_format,
        labels=str(result.labels),
        point_cloud_models=list(result.point_cloud_models),
    )
    _report(summary, out, as_json)
    if not as_json:
        kind = "the authors' format" if result.pose_format == "authors" else "a scenes.txt table"
        info(f"  poses: {result.poses} ({kind}), labels: {result.labels}")
        if result.point_cloud_models:
            info(
                "  point-cloud models (their mesh for collision checks and placement is the "
                "convex hull of their points): " + ", ".join(result.point_cloud_models)
            )


@dataset.command()
@click.argument("directory", type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="PNG file to write the contact sheet to.",
)
@click.option(
    "--per-relation",
    type=click.IntRange(1, 100),
    default=4,
    show_default=True,
    help="Example scenes shown per relation.",
)
@seed_option
def preview(directory: Path, out: Path, per_relation: int, seed: int) -> None:
    """Render a contact sheet of example scenes per relation (reference blue, object red).

    \b
    Example:
      teachbot dataset preview data/synthetic --out sheet.png
    """
    from teachbot.datasets import load_dataset
    from teachbot.datasets.preview import contact_sheet

    if per_relation < 1:
        raise InputError(f"--per-relation must be at least 1, got {per_relation}")
    written = contact_sheet(load_dataset(directory), out, per_relation=per_relation, seed=seed)
    info(f"wrote {written}")
