"""``teachbot models``: the built-in object models (name, kind, size)."""

from __future__ import annotations

import click

from teachbot.cli.common import emit_json, json_option


def model_rows() -> list[dict]:
    """Every built-in model: ``name``, ``spec``, ``kind`` and its size (m, x × y × z)."""
    from teachbot.datasets.objects import HOUSEHOLD_OBJECTS, object_kind
    from teachbot.geometry import builtin_names, load_model

    names = [n for n in HOUSEHOLD_OBJECTS if n in builtin_names()]
    names += [n for n in builtin_names() if n not in names]  # registered by plugins
    rows = []
    for name in names:
        model = load_model(f"builtin:{name}")
        rows.append(
            {
                "name": name,
                "spec": f"builtin:{name}",
                "kind": object_kind(name) or "other",
                "size": [round(float(v), 4) for v in model.extents],
            }
        )
    return rows


@click.command()
@json_option
def models(as_json: bool) -> None:
    """List the built-in object models a scene or a placement can use (builtin:NAME).

    Sizes are the model's extents in metres (x × y × z, z up).  Mesh files (OBJ, STL, PLY,
    GLB, DAE) can be used wherever a model is asked for, too.

    \b
    Examples:
      teachbot models
      teachbot models --json
    """
    rows = model_rows()
    if as_json:
        emit_json(rows)
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(box=None, pad_edge=False, header_style="bold")
    for column in ("name", "kind", "size (cm, x × y × z)"):
        table.add_column(column, no_wrap=True)
    for row in rows:
        size = " × ".join(f"{100 * v:.1f}" for v in row["size"])
        table.add_row(row["name"], row["kind"], size)
    Console().print(table)
