"""``teachbot describe``: print scenes' relation descriptors."""

from __future__ import annotations

import itertools
from pathlib import Path

import click
import numpy as np

from teachbot.cli.common import emit_json, json_option, preset_option
from teachbot.descriptor import get_preset
from teachbot.geometry import DEFAULT_LEAF, MAX_LEAF, MIN_LEAF, check_leaf
from teachbot.scene import load_scene

_BLOCK_TITLES = {
    "theta": "h_θ  angle θ = ∠(r, d)",
    "phi": "h_φ  angle φ about r, against gravity",
    "distance": "h_d  nearest pair distances",
    "orientation": "h_o  the object's own points against gravity",
    "footprint": "h_c  the object's points over the reference's footprint",
}
_BAR_WIDTH = 40


def _bin_labels(block: str, count: int, edges: tuple[float, ...]) -> list[str]:
    if block == "footprint":
        return ["inside", "beside a side", "beside a corner"]
    if block == "distance":
        cm = [f"{e * 100:g}" for e in edges]
        return (
            [f"≤{cm[0]} cm"]
            + [f"{a}–{b} cm" for a, b in itertools.pairwise(cm)]
            + [f">{cm[-1]} cm"]
        )
    width = 180 / count
    return [f"{i * width:3.0f}–{(i + 1) * width:3.0f}°" for i in range(count)]


def format_descriptor(values: np.ndarray, preset_name: str) -> str:
    """The three histograms of a descriptor as labelled text bar charts."""
    preset = get_preset(preset_name)
    lines = []
    for block, sl in preset.blocks.items():
        part = values[sl]
        lines.append(_BLOCK_TITLES[block])
        labels = _bin_labels(block, len(part), preset.distance_edges)
        pad = max(len(label) for label in labels)
        for label, value in zip(labels, part, strict=True):
            bar = "█" * round(value * _BAR_WIDTH)
            lines.append(f"  {label:>{pad}} {value:7.4f} {bar}")
    return "\n".join(lines)


@click.command()
@click.argument("scenes", nargs=-1, required=True, type=click.Path(path_type=Path))
@preset_option()
@click.option(
    "--leaf",
    type=float,
    default=DEFAULT_LEAF,
    show_default=True,
    help=f"Voxel size (m) the object clouds are downsampled to ({MIN_LEAF:g} to {MAX_LEAF:g}).",
)
@json_option
def describe(scenes: tuple[Path, ...], preset: str, leaf: float, as_json: bool) -> None:
    """Print the relation descriptor f(s) = [h_θ, h_φ, h_d] of each SCENE file.

    \b
    Example:
      teachbot describe examples/cylinder_on_box.json
      teachbot describe examples/*.json --json
    """
    leaf = check_leaf(leaf, "--leaf")
    results = []
    for path in scenes:
        scene = load_scene(path)
        results.append({"scene": str(path), "descriptor": scene.descriptor(preset, leaf).tolist()})
    if as_json:
        emit_json(results)
        return
    for item in results:
        click.echo(f"{item['scene']}  ({preset}, leaf {leaf:g} m)")
        click.echo(format_descriptor(np.asarray(item["descriptor"]), preset))
        click.echo()
