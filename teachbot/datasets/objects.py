"""The household object library: ≥ 25 models built from trimesh primitives.

Every model stands in its own frame with its bottom on z = 0 and its footprint centred in
x / y, at a realistic household size (metres).  Containers are really open and hollow.
Importing this module registers each model as ``builtin:NAME`` (`teachbot.geometry.load_model`
imports it on demand).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from teachbot.errors import ModelLoadError
from teachbot.geometry import (
    ObjectModel,
    bowl_mesh,
    box_mesh,
    cylinder_mesh,
    load_model,
    open_box_mesh,
    open_cup_mesh,
    plate_mesh,
    register_builtin,
    register_builtin_resolver,
    revolved_mesh,
)
from teachbot.lazy_module import LazyModule

trimesh = LazyModule("trimesh")

SECTIONS = 32  # facets around revolved shapes: keeps meshes small for fast collision checks

# Kinds decide which relations an object takes part in (see `teachbot.datasets.synthetic`).
CONTAINER = "container"  # open and hollow: cups, bowls, pots, open boxes
BOX = "box"  # closed box with a flat top
CYLINDER = "cylinder"  # cans, shakers
BOTTLE = "bottle"  # tall, narrow at the top
FLAT = "flat"  # plates, lids, boards, books
UTENSIL = "utensil"  # long and thin; never stands upright on its own
KINDS = (CONTAINER, BOX, CYLINDER, BOTTLE, FLAT, UTENSIL)


@dataclass(frozen=True)
class HouseholdObject:
    """One model of the library: its name, kind and how to build its mesh."""

    name: str
    kind: str
    build: Callable[[], trimesh.Trimesh]


def _standing(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Move a mesh so its bottom is on z = 0 and its footprint is centred in x / y."""
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def _join(*parts: trimesh.Trimesh) -> trimesh.Trimesh:
    return _standing(trimesh.util.concatenate(list(parts)))


def _moved(mesh: trimesh.Trimesh, offset: tuple[float, float, float]) -> trimesh.Trimesh:
    mesh.apply_translation(offset)
    return mesh


def _cylinder(radius: float, height: float) -> trimesh.Trimesh:
    return cylinder_mesh(radius, height, sections=SECTIONS)


def _revolved(profile: list[tuple[float, float]]) -> trimesh.Trimesh:
    return revolved_mesh(profile, sections=SECTIONS)


# --------------------------------------------------------------------------- shapes


def _milk_carton() -> trimesh.Trimesh:
    """A carton with a gable top (not a flat support)."""
    w, d, h, ridge = 0.07, 0.07, 0.19, 0.025
    corners = [(sx * w / 2, sy * d / 2, z) for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, h)]
    ridge_points = [(0.0, sy * d / 2, h + ridge) for sy in (-1, 1)]
    return _standing(trimesh.convex.convex_hull(np.array(corners + ridge_points)))


def _lid(extents: tuple[float, float, float]) -> trimesh.Trimesh:
    """A box lid: an open box turned upside down (flat top, rim pointing down)."""
    mesh = open_box_mesh(extents, wall=0.004)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]))
    return _standing(mesh)


def _drawer() -> trimesh.Trimesh:
    body = open_box_mesh((0.30, 0.24, 0.10), wall=0.008)
    handle = _moved(box_mesh((0.10, 0.02, 0.015)), (0.0, -0.125, 0.045))
    return _join(body, handle)


def _cup(radius: float, height: float, wall: float = 0.004, taper: float = 0.0) -> trimesh.Trimesh:
    """A hollow cup, optionally narrower at the foot by ``taper`` metres."""
    if taper == 0.0:
        return _standing(open_cup_mesh(radius, height, wall))
    foot = radius - taper
    return _standing(
        _revolved(
            [
                (0.0, 0.0),
                (foot, 0.0),
                (radius, height),
                (radius - wall, height),
                (foot - wall, wall),
                (0.0, wall),
            ]
        )
    )


def _mug() -> trimesh.Trimesh:
    radius, height = 0.042, 0.095
    body = open_cup_mesh(radius, height, wall=0.005)
    bar = 0.012
    upper = _moved(box_mesh((0.032, bar, bar)), (radius + 0.014, 0.0, 0.070))
    lower = _moved(box_mesh((0.032, bar, bar)), (radius + 0.014, 0.0, 0.015))
    side = _moved(box_mesh((bar, bar, 0.067)), (radius + 0.030 - bar / 2, 0.0, 0.015))
    return _join(body, upper, lower, side)


def _pot() -> trimesh.Trimesh:
    radius, height = 0.10, 0.13
    body = open_cup_mesh(radius, height, wall=0.005)
    handles = [
        _moved(box_mesh((0.035, 0.05, 0.012)), (s * (radius + 0.0165), 0.0, 0.105)) for s in (-1, 1)
    ]
    return _join(body, *handles)


def _bottle(
    body_radius: float, body_height: float, neck_radius: float, height: float
) -> trimesh.Trimesh:
    shoulder = body_height + 0.6 * (body_radius - neck_radius) + 0.01
    return _standing(
        _revolved(
            [
                (0.0, 0.0),
                (body_radius, 0.0),
                (body_radius, body_height),
                (neck_radius, shoulder),
                (neck_radius, height),
                (0.0, height),
            ]
        )
    )


def _shampoo_bottle() -> trimesh.Trimesh:
    body = box_mesh((0.07, 0.04, 0.17))
    cap = _moved(_cylinder(0.016, 0.03), (0.0, 0.0, 0.17))
    return _join(body, cap)


def _salt_shaker() -> trimesh.Trimesh:
    r = 0.021
    dome = [(r * np.cos(a), 0.075 + 0.015 * np.sin(a)) for a in np.linspace(0.0, np.pi / 2, 5)]
    return _standing(_revolved([(0.0, 0.0), (r, 0.0), *dome]))


def _pepper_shaker() -> trimesh.Trimesh:
    return _join(_cylinder(0.018, 0.085), _moved(_cylinder(0.014, 0.02), (0.0, 0.0, 0.085)))


def _spoon() -> trimesh.Trimesh:
    """A spoon modelled standing on its handle end, bowl up (its long axis is z)."""
    handle = box_mesh((0.012, 0.004, 0.11))
    bowl = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    bowl.apply_scale((0.021, 0.007, 0.032))
    bowl.apply_translation((0.0, 0.0, 0.11 + 0.026))
    return _join(handle, bowl)


def _marker() -> trimesh.Trimesh:
    return _join(_cylinder(0.009, 0.12), _moved(_cylinder(0.010, 0.025), (0.0, 0.0, 0.115)))


def _pot_lid() -> trimesh.Trimesh:
    return _join(_cylinder(0.105, 0.008), _moved(_cylinder(0.015, 0.025), (0.0, 0.0, 0.008)))


# --------------------------------------------------------------------------- the library

_LIBRARY: tuple[HouseholdObject, ...] = (
    HouseholdObject("cereal_box", BOX, lambda: box_mesh((0.19, 0.07, 0.27))),
    HouseholdObject("tea_box", BOX, lambda: box_mesh((0.14, 0.075, 0.065))),
    HouseholdObject("sweetener_box", BOX, lambda: box_mesh((0.09, 0.055, 0.045))),
    HouseholdObject("cracker_box", BOX, lambda: box_mesh((0.21, 0.15, 0.055))),
    HouseholdObject("shoe_box", BOX, lambda: box_mesh((0.32, 0.19, 0.115))),
    HouseholdObject("juice_carton", BOX, lambda: box_mesh((0.095, 0.065, 0.16))),
    HouseholdObject("milk_carton", BOX, _milk_carton),
    HouseholdObject("book", FLAT, lambda: box_mesh((0.24, 0.17, 0.03))),
    HouseholdObject("cutting_board", FLAT, lambda: box_mesh((0.30, 0.20, 0.015))),
    HouseholdObject("small_box_lid", FLAT, lambda: _lid((0.168, 0.128, 0.02))),
    HouseholdObject("small_box_flat_lid", FLAT, lambda: box_mesh((0.164, 0.124, 0.008))),
    HouseholdObject("pot_lid", FLAT, _pot_lid),
    HouseholdObject("plate", FLAT, lambda: _standing(plate_mesh(0.12, 0.022))),
    HouseholdObject("small_plate", FLAT, lambda: _standing(plate_mesh(0.08, 0.016))),
    HouseholdObject(
        "small_open_box", CONTAINER, lambda: _standing(open_box_mesh((0.16, 0.12, 0.07)))
    ),
    HouseholdObject("drawer", CONTAINER, _drawer),
    HouseholdObject("cup", CONTAINER, lambda: _cup(0.04, 0.09)),
    HouseholdObject("glass", CONTAINER, lambda: _cup(0.037, 0.12, wall=0.003, taper=0.007)),
    HouseholdObject("mug", CONTAINER, _mug),
    HouseholdObject("bowl_small", CONTAINER, lambda: _standing(bowl_mesh(0.065, 0.05))),
    HouseholdObject("bowl_large", CONTAINER, lambda: _standing(bowl_mesh(0.10, 0.07, wall=0.005))),
    HouseholdObject("pot", CONTAINER, _pot),
    HouseholdObject("soda_can", CYLINDER, lambda: _cylinder(0.033, 0.122)),
    HouseholdObject("food_can", CYLINDER, lambda: _cylinder(0.042, 0.11)),
    HouseholdObject("tuna_can", CYLINDER, lambda: _cylinder(0.043, 0.04)),
    HouseholdObject("salt_shaker", CYLINDER, _salt_shaker),
    HouseholdObject("pepper_shaker", CYLINDER, _pepper_shaker),
    HouseholdObject("cleaner_bottle", BOTTLE, lambda: _bottle(0.045, 0.19, 0.015, 0.27)),
    HouseholdObject("oil_bottle", BOTTLE, lambda: _bottle(0.035, 0.19, 0.012, 0.28)),
    HouseholdObject("shampoo_bottle", BOTTLE, _shampoo_bottle),
    HouseholdObject("spoon", UTENSIL, _spoon),
    HouseholdObject("marker", UTENSIL, _marker),
)

LIBRARY: dict[str, HouseholdObject] = {item.name: item for item in _LIBRARY}
HOUSEHOLD_OBJECTS: tuple[str, ...] = tuple(LIBRARY)


def object_kind(name: str) -> str | None:
    """The kind of a household model (``container``, ``box``, ``cylinder``, ``bottle``,
    ``flat``, ``utensil``), or ``None`` for a model that is not in the library.

    Parameters
    ----------
    name : str
        A library name, with or without the ``builtin:`` prefix.
    """
    item = LIBRARY.get(model_family(name if name.startswith("builtin:") else f"builtin:{name}"))
    return None if item is None else item.kind


# --------------------------------------------------------------------------- families
#
# Every library model is also a family: ``builtin:NAME@SXxSYxSZ`` is NAME scaled by SX, SY
# (footprint) and SZ (height) about its own origin (the footprint's centre on the table),
# so it still stands on z = 0.  The dataset generator draws such instances, so that two
# scenes rarely share an identical object and a metric cannot learn objects by heart.

INSTANCE_SEPARATOR = "@"
SCALE_LIMITS = (0.25, 4.0)  # accepted scale factors of an instance name
_ROUND = frozenset(
    {
        "plate",
        "small_plate",
        "pot_lid",
        "cup",
        "glass",
        "mug",
        "bowl_small",
        "bowl_large",
        "pot",
        "soda_can",
        "food_can",
        "tuna_can",
        "salt_shaker",
        "pepper_shaker",
        "cleaner_bottle",
        "oil_bottle",
        "marker",
        "spoon",
    }
)
# Per kind: log-uniform ranges of the footprint and height scale factors of an instance.
# Boxes vary their proportions freely (a tea box becomes a cereal box or a flat carton);
# the others keep their character (a plate stays flat, a bottle slim).
_SCALES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    BOX: ((0.6, 1.6), (0.55, 1.7)),
    FLAT: ((0.75, 1.35), (0.7, 1.4)),
    CONTAINER: ((0.8, 1.25), (0.75, 1.35)),
    CYLINDER: ((0.75, 1.3), (0.7, 1.5)),
    BOTTLE: ((0.85, 1.2), (0.8, 1.2)),
    UTENSIL: ((0.85, 1.15), (0.8, 1.25)),
}


def instance_spec(name: str, scale: tuple[float, float, float]) -> str:
    """The ``builtin:NAME@SXxSYxSZ`` spec of an instance of family ``name``."""
    sx, sy, sz = (float(v) for v in scale)
    return f"builtin:{name}{INSTANCE_SEPARATOR}{sx:.3f}x{sy:.3f}x{sz:.3f}"


def draw_instance(name: str, rng: np.random.Generator) -> str:
    """A random instance of family ``name`` (its spec), with the kind's proportions."""
    footprint, height = _SCALES[LIBRARY[name].kind]

    def draw(bounds: tuple[float, float]) -> float:
        return float(np.exp(rng.uniform(np.log(bounds[0]), np.log(bounds[1]))))

    sx = draw(footprint)
    sy = sx if name in _ROUND else draw(footprint)
    return instance_spec(name, (sx, sy, draw(height)))


def instance_scale(spec: str) -> tuple[float, float, float] | None:
    """The (SX, SY, SZ) of an instance spec, ``None`` for a plain model.

    Raises
    ------
    ModelLoadError
        A malformed instance name or a scale outside `SCALE_LIMITS`.
    """
    body = str(spec).removeprefix("builtin:")
    if INSTANCE_SEPARATOR not in body:
        return None
    name, _, params = body.partition(INSTANCE_SEPARATOR)
    parts = params.split("x")
    try:
        scale = tuple(float(v) for v in parts)
    except ValueError:
        scale = ()
    if name not in LIBRARY or len(scale) != 3:
        raise ModelLoadError(f"builtin:{body}: not an instance name (FAMILY@SXxSYxSZ)")
    low, high = SCALE_LIMITS
    if not all(np.isfinite(v) and low <= v <= high for v in scale):
        raise ModelLoadError(f"builtin:{body}: scale factors must lie in [{low}, {high}]")
    return scale  # type: ignore[return-value]


def _resolve_instance(body: str, seed: int) -> ObjectModel | None:
    """The model of ``FAMILY@SXxSYxSZ`` (`teachbot.geometry.register_builtin_resolver`): the
    family's mesh and surface samples scaled (cheap: no new sampling).  The model keeps
    ``instance_of = (family model, scale)``, from which its analysis is scaled too."""
    name = body.partition(INSTANCE_SEPARATOR)[0]
    if name not in LIBRARY:
        return None
    scale = np.asarray(instance_scale(body), dtype=float)
    family = load_model(model_spec(name), seed=seed)
    mesh = trimesh.Trimesh(family.mesh.vertices * scale, family.mesh.faces, process=False)
    model = ObjectModel(name=f"builtin:{body}", mesh=mesh, points=family.points * scale)
    model.instance_of = (family, tuple(scale))  # read by `teachbot.datasets.analysis`
    return model


def model_family(spec: str) -> str:
    """The model family of a model spec: ``builtin:cup@0.91x0.91x1.12`` and ``builtin:cup``
    are both ``cup``; a mesh file path is its own family."""
    spec = str(spec)
    if not spec.startswith("builtin:"):
        return spec
    return spec.removeprefix("builtin:").split(INSTANCE_SEPARATOR, 1)[0]


def model_spec(name: str) -> str:
    """The ``builtin:NAME`` spec of a library model."""
    return f"builtin:{name}"


for _item in _LIBRARY:
    register_builtin(_item.name, _item.build)
register_builtin_resolver(_resolve_instance)
