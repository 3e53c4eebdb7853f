"""Simple parametric meshes standing on the table plane z = 0: boxes, cylinders, revolved
profiles (cups, bowls, plates) and open boxes.

`teachbot.geometry` registers a few of them as built-in models and re-exports them.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from teachbot.lazy_module import LazyModule

trimesh = LazyModule("trimesh")


def box_mesh(extents: Iterable[float], on_table: bool = True) -> trimesh.Trimesh:
    """A closed box; with ``on_table`` its bottom face lies on z = 0."""
    ext = np.asarray(list(extents), dtype=float)
    mesh = trimesh.creation.box(extents=ext)
    if on_table:
        mesh.apply_translation([0.0, 0.0, ext[2] / 2])
    return mesh


def cylinder_mesh(radius: float, height: float, sections: int = 48) -> trimesh.Trimesh:
    """A closed cylinder standing on z = 0, axis z."""
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    mesh.apply_translation([0.0, 0.0, height / 2])
    return mesh


def revolved_mesh(profile: Iterable[tuple[float, float]], sections: int = 48) -> trimesh.Trimesh:
    """Revolve a closed (radius, z) profile about the z axis: cups, bowls, plates, bottles.

    The profile runs from the axis at the bottom, outward and up the outer wall, over the
    rim, and back down the inner wall to the axis; it is closed automatically.
    """
    line = np.asarray(list(profile), dtype=float)
    return trimesh.creation.revolve(line, sections=sections)


def open_cup_mesh(radius: float, height: float, wall: float = 0.004) -> trimesh.Trimesh:
    """A hollow cup open at the top, standing on z = 0."""
    return revolved_mesh(
        [
            (0.0, 0.0),
            (radius, 0.0),
            (radius, height),
            (radius - wall, height),
            (radius - wall, wall),
            (0.0, wall),
        ]
    )


def bowl_mesh(radius: float, height: float, wall: float = 0.004) -> trimesh.Trimesh:
    """A hollow bowl (flared wall) open at the top, standing on z = 0."""
    foot = 0.5 * radius
    steps = np.linspace(0.0, 1.0, 8)
    outer = [(foot + (radius - foot) * np.sin(s * np.pi / 2), height * s) for s in steps]
    inner = [(max(r - wall, 0.0), max(z, wall)) for r, z in reversed(outer)]
    return revolved_mesh([(0.0, 0.0), *outer, *inner, (0.0, wall)])


def plate_mesh(radius: float, height: float = 0.02, wall: float = 0.003) -> trimesh.Trimesh:
    """A flat plate with a low raised rim, standing on z = 0."""
    well = 0.7 * radius
    return revolved_mesh(
        [
            (0.0, 0.0),
            (well, 0.0),
            (radius, height),
            (radius - wall, height),
            (well - wall, wall),
            (0.0, wall),
        ]
    )


def open_box_mesh(extents: Iterable[float], wall: float = 0.005) -> trimesh.Trimesh:
    """A box without a lid (a drawer, a tray), standing on z = 0, open at the top."""
    sx, sy, sz = (float(v) for v in extents)
    parts = [box_mesh((sx, sy, wall))]
    inner_h = sz - wall
    for sign in (-1.0, 1.0):
        wall_x = box_mesh((wall, sy, inner_h))
        wall_x.apply_translation([sign * (sx - wall) / 2, 0.0, wall])
        wall_y = box_mesh((sx - 2 * wall, wall, inner_h))
        wall_y.apply_translation([0.0, sign * (sy - wall) / 2, wall])
        parts += [wall_x, wall_y]
    return trimesh.util.concatenate(parts)
