"""``teachbot eval``: the paper's experiments (``knn``, ``tsne``; ``generalize`` when present)."""

from __future__ import annotations

import importlib
import importlib.util
import time
from pathlib import Path
from typing import Any

import click

from teachbot.cli.common import emit_json, info, json_option, preset_option, seed_option
from teachbot.descriptor import DEFAULT_PRESET
from teachbot.errors import InputError

# Sub-commands living in modules of their own, imported when used (hidden if absent).
_LAZY: dict[str, tuple[str, str]] = {
    "generalize": ("teachbot.cli.evaluate_generalize", "generalize"),
    "interactive": ("teachbot.cli.evaluate_interactive", "interactive"),
}


class EvalGroup(click.Group):
    """The built-in sub-commands plus the lazily imported ones of `_LAZY`."""

    @staticmethod
    def _available(name: str) -> bool:
        return importlib.util.find_spec(_LAZY[name][0]) is not None

    def list_commands(self, ctx: click.Context) -> list[str]:
        lazy = [name for name in _LAZY if self._available(name)]
        return sorted(set(super().list_commands(ctx)) | set(lazy))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        command = super().get_command(ctx, name)
        if command is None and name in _LAZY and self._available(name):
            module, attribute = _LAZY[name]
            command = getattr(importlib.import_module(module), attribute)
        return command


dataset_option = click.option(
    "--dataset",
    "dataset_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Dataset folder (scenes/, labels.tsv, cross_validation_splits/) "
    "[default: the synthetic dataset, generated with --seed].",
)


@click.group(cls=EvalGroup)
def evaluate() -> None:
    """Reproduce the paper's experiments."""


def _console():
    from rich.console import Console

    return Console(stderr=True)


def _load_base(dataset_dir: Path | None, seed: int, preset: str = DEFAULT_PRESET):
    """The dataset's base relations (a `Dataset` view) with a status line while loading."""
    from teachbot import datasets

    with _console().status("preparing the dataset (generated and described on first use)…"):
        if dataset_dir is not None:
            if not dataset_dir.is_dir():
                raise InputError(f"--dataset {dataset_dir}: no such folder")
            dataset = datasets.load_dataset(dataset_dir)
        else:
            dataset = datasets.default_dataset(seed=seed)
        base = dataset.base()
        X = base.descriptors(preset)
    return base, X


@evaluate.command()
@dataset_option
@click.option(
    "--splits",
    "split_count",
    type=click.IntRange(1, 1000),
    default=15,
    show_default=True,
    help="Number of the dataset's train/test splits to use.",
)
@click.option(
    "--k",
    "k",
    type=click.IntRange(1, 1000),
    default=5,
    show_default=True,
    help="Scenes retrieved per test scene (success: a majority similar).",
)
@click.option(
    "--protocol",
    type=click.Choice(["random", "new-objects"]),
    default="random",
    show_default=True,
    help="random: the dataset's train/test splits (Table I); new-objects: object-disjoint "
    "partitions (test scenes use only objects no training scene uses).",
)
@click.option(
    "--partitions",
    "partition_count",
    type=click.IntRange(1, 1000),
    default=15,
    show_default=True,
    help="Object-disjoint partitions (with --protocol new-objects), seeded by --seed.",
)
@preset_option()
@seed_option
@json_option
def knn(
    dataset_dir: Path | None,
    split_count: int,
    k: int,
    protocol: str,
    partition_count: int,
    preset: str,
    seed: int,
    as_json: bool,
) -> None:
    """The paper's Table I: k-NN retrieval success of nine distances.

    Each metric is fitted on a split's training scenes only; a test scene is a success
    when at least 3 of its 5 nearest training scenes are similar to it.

    With --protocol new-objects, each partition splits the object models in two at random;
    the metrics are fitted on the scenes whose two objects are both in one half, and each
    scene whose two objects are both in the other half retrieves its 5 nearest among those
    scenes (itself excluded): how well the metrics carry over to objects never seen.

    \b
    Example:
      teachbot eval knn
      teachbot eval knn --splits 5 --json
      teachbot eval knn --protocol new-objects --partitions 15 --json
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from teachbot.evaluation.knn import (
        dataset_splits,
        knn_experiment,
        object_partitions,
        scene_models,
    )

    if split_count < 1:
        raise InputError(f"--splits must be at least 1, got {split_count}")
    if k < 1:
        raise InputError(f"--k must be at least 1, got {k}")
    base, X = _load_base(dataset_dir, seed, preset)
    if protocol == "new-objects":
        splits = object_partitions(scene_models(base), partition_count, seed=seed, k=k)
        split_count = len(splits)
    else:
        splits = dataset_splits(base)
        if len(splits) < split_count:
            raise InputError(
                f"the dataset has {len(splits)} splits, --splits asks for {split_count}"
            )
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=_console(), transient=True) as bar:
        task = bar.add_task("fitting", total=None)

        def progress(done: int, total: int, label: str) -> None:
            bar.update(task, completed=done, total=total, description=label)

        start = time.perf_counter()
        result = knn_experiment(
            X,
            base.similarity(),
            splits[:split_count],
            k=k,
            progress=progress,
            retrieve_from="test" if protocol == "new-objects" else "train",
        )
    unit = "partitions" if protocol == "new-objects" else "splits"
    info(
        f"{len(result.methods)} methods × {result.splits} {unit} in "
        f"{time.perf_counter() - start:.1f} s"
    )
    if as_json:
        emit_json({**result.to_json(), "preset": preset})
        return
    _print_table(result)


def _print_table(result: Any) -> None:
    from rich.console import Console
    from rich.table import Table

    best = result.best()
    if result.protocol == "new-objects":
        title = f"{result.k}-NN retrieval among new objects, {result.splits} partitions"
    else:
        title = f"{result.k}-NN retrieval, {result.splits} splits"
    table = Table(
        title=title,
        caption=f"success: ≥ {result.k // 2 + 1} of {result.k} similar",
    )
    table.add_column("Method")
    table.add_column("Accuracy (%)", justify="right")
    for method in result.methods:
        text = f"{100 * method.mean:.2f} ± {100 * method.std:.2f}"
        style = "bold" if method is best else None
        table.add_row(method.name, text, style=style)
    console = Console()
    console.print(table)
    learned = [m for m in result.methods if m.learned]
    if learned:
        times = ", ".join(
            f"{m.name} {sum(m.fit_seconds) / len(m.fit_seconds):.2f} s" for m in learned
        )
        console.print(f"mean fit time per split: {times}")


@evaluate.command(short_help="The paper's Fig. 6: t-SNE of six relations under LMNN.")
@dataset_option
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=Path("tsne.png"),
    show_default=True,
    help="Image to write (PNG, SVG or PDF).",
)
@click.option(
    "--train-relations",
    default="on_top,inside,next_to",
    show_default=True,
    help="Comma-separated relations LMNN is trained on.",
)
@seed_option
@json_option
def tsne(
    dataset_dir: Path | None, out: Path, train_relations: str, seed: int, as_json: bool
) -> None:
    """The paper's Fig. 6: LMNN trained on three relations, all six embedded with t-SNE.

    \b
    Example:
      teachbot eval tsne --out tsne.png
    """
    from teachbot.evaluation.tsne import plot_tsne, resolve_relations, tsne_embedding

    chosen = [name.strip() for name in train_relations.split(",") if name.strip()]
    if not chosen:
        raise InputError("--train-relations needs at least one relation")
    if out.parent and not out.parent.exists():
        raise InputError(f"--out {out}: folder {out.parent} does not exist")
    base, X = _load_base(dataset_dir, seed)
    relations = [str(r) for r in base.relations]
    chosen = resolve_relations(chosen, relations)
    with _console().status("fitting LMNN and embedding with t-SNE…"):
        embedding = tsne_embedding(X, relations, chosen, seed=seed)
        plot_tsne(embedding, relations, chosen, out)
    if as_json:
        emit_json(
            {
                "out": str(out),
                "scenes": len(relations),
                "train_relations": chosen,
                "relations": sorted(set(relations)),
            }
        )
        return
    info(f"wrote {out} ({len(relations)} scenes; trained on {', '.join(chosen)})")
