"""A contact sheet of example scenes per relation (matplotlib 3-D, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teachbot.datasets.layout import Dataset

REFERENCE_COLOUR = "#3b6fd6"  # reference objects blue, moving objects red (as in the viewer)
OBJECT_COLOUR = "#d83a34"


def _shaded_faces(mesh, pose, colour: str, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """World-space triangles of a posed mesh and their lit RGBA colours."""
    import matplotlib.colors as mcolors

    vertices = pose.apply(np.asarray(mesh.vertices))
    triangles = vertices[np.asarray(mesh.faces)]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = normals / np.where(lengths > 0, lengths, 1.0)
    shade = 0.45 + 0.55 * np.abs(normals @ np.array([0.4, -0.5, 0.77]))
    rgba = np.empty((len(triangles), 4))
    rgba[:, :3] = np.clip(np.array(mcolors.to_rgb(colour))[None] * shade[:, None], 0.0, 1.0)
    rgba[:, 3] = alpha
    return triangles, rgba


def draw_scene(ax, scene) -> None:
    """Draw ``scene`` (both meshes, lit, over a grey table plane) on a 3-D matplotlib axes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    # One collection for both meshes, so matplotlib depth-sorts their faces together; the
    # reference is see-through so that objects inside containers stay visible.
    ref_faces, ref_colours = _shaded_faces(
        scene.reference_model().mesh, scene.reference.pose, REFERENCE_COLOUR, 0.45
    )
    obj_faces, obj_colours = _shaded_faces(
        scene.object_model().mesh, scene.object.pose, OBJECT_COLOUR, 0.95
    )
    ax.add_collection3d(
        Poly3DCollection(
            np.concatenate([ref_faces, obj_faces]),
            facecolors=np.concatenate([ref_colours, obj_colours]),
            linewidths=0,
        )
    )
    points = np.concatenate([ref_faces, obj_faces]).reshape(-1, 3)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2
    half = max(float(np.max(hi - lo)) / 2, 0.05) * 1.05
    floor = float(scene.reference.pose.apply(scene.reference_model().mesh.vertices)[:, 2].min())
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(floor, floor + 2 * half)
    ax.set_box_aspect((1, 1, 1))
    # The table plane under the scene, so support is visible.
    xx, yy = np.meshgrid([centre[0] - half, centre[0] + half], [centre[1] - half, centre[1] + half])
    ax.plot_surface(xx, yy, np.full_like(xx, floor), color="#cccccc", alpha=0.35)
    ax.view_init(elev=22, azim=-60)
    ax.set_axis_off()


def contact_sheet(dataset: Dataset, out: str | Path, per_relation: int = 4, seed: int = 0) -> Path:
    """Render ``per_relation`` example scenes of every relation into one PNG.

    Parameters
    ----------
    dataset : Dataset
    out : path
        PNG file written.
    per_relation : int
        Columns of the sheet (fewer when a relation has fewer scenes).
    seed : int
        Which examples are picked.

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_relation: dict[str, list] = {}
    for scene in dataset.scenes:
        by_relation.setdefault(scene.relation or "(none)", []).append(scene)
    rng = np.random.default_rng(seed)
    rows = list(by_relation)
    figure = plt.figure(figsize=(3.0 * per_relation, 3.0 * len(rows)), dpi=80)
    for r, relation in enumerate(rows):
        scenes = by_relation[relation]
        picks = rng.choice(len(scenes), size=min(per_relation, len(scenes)), replace=False)
        for c, index in enumerate(sorted(picks)):
            scene = scenes[index]
            ax = figure.add_subplot(
                len(rows), per_relation, r * per_relation + c + 1, projection="3d"
            )
            draw_scene(ax, scene)
            ref = Path(scene.reference.model.removeprefix("builtin:")).stem
            obj = Path(scene.object.model.removeprefix("builtin:")).stem
            ax.set_title(f"{scene.name}\n{obj} → {ref}", fontsize=8)
    figure.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)
    plt.close(figure)
    return out
