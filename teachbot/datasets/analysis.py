"""What a model offers to a relation: its footprint, flat top, corners and cavity.

Everything is measured on the mesh itself (ray casts and vertex hulls), so it works for the
household library and for imported meshes alike.  Results are cached per model.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from teachbot.datasets import polygons
from teachbot.geometry import ObjectModel

TOP_BAND = 0.002  # vertices this close to the highest z form the top face
MIN_CAVITY_DEPTH = 0.02  # a downward ray must go this far below the top to find a cavity
CAVITY_RAYS = 36


@dataclass(frozen=True)
class Cavity:
    """The inside of an open container, in the model's frame.

    Attributes
    ----------
    floor : float
        Height of the inner floor below the opening.
    rim : float
        Height of the rim.
    low : (n, 2) ndarray
        Inner cross-section a little above the floor (where objects stand).
    opening : (n, 2) ndarray
        Inner cross-section just below the rim.
    """

    floor: float
    rim: float
    low: np.ndarray
    opening: np.ndarray

    @property
    def depth(self) -> float:
        return self.rim - self.floor

    @property
    def inner_radius(self) -> float:
        """Radius of the largest circle about the low section's centroid that fits inside."""
        return float(polygons.signed_distances(self.low, polygons.centroid(self.low)[None])[0])


@dataclass(frozen=True)
class ModelInfo:
    """Geometric facts about a model in its own frame (z up, resting on z = 0)."""

    model: ObjectModel
    vertices: np.ndarray
    centroid: np.ndarray
    footprint: np.ndarray
    top: float
    top_polygon: np.ndarray
    flat_top: bool
    corners: np.ndarray
    cavity: Cavity | None

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def height(self) -> float:
        return float(self.vertices[:, 2].max() - self.vertices[:, 2].min())

    @property
    def radius(self) -> float:
        """Largest horizontal distance of the mesh from the model's z axis."""
        return float(np.linalg.norm(self.vertices[:, :2], axis=1).max())

    @property
    def top_inradius(self) -> float:
        """Radius of the largest circle about the top face's centroid inside the top face."""
        centre = polygons.centroid(self.top_polygon)
        return float(polygons.signed_distances(self.top_polygon, centre[None])[0])


# Bounded: a generated dataset draws thousands of object instances, each analysed once or
# twice; the library's few dozen models are cheap to analyse again when evicted.
_CACHE: OrderedDict[int, ModelInfo] = OrderedDict()
_CACHE_SIZE = 1024
_LOCK = threading.Lock()


def model_info(model: ObjectModel) -> ModelInfo:
    """The (cached) `ModelInfo` of a model."""
    key = id(model)
    with _LOCK:
        cached = _CACHE.get(key)
    if cached is not None and cached.model is model:
        return cached
    source = getattr(model, "instance_of", None)  # (family model, scale) of an instance
    info = _analyse(model) if source is None else _scaled(model_info(source[0]), model, source[1])
    with _LOCK:
        _CACHE[key] = info
        _CACHE.move_to_end(key)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return info


def posed_info(model: ObjectModel, rotation: np.ndarray) -> ModelInfo:
    """The info of a model after a rotation (a reference that lies or leans in its scene).

    Not cached: the rotated model is analysed afresh (rays), a few tens of milliseconds.
    """
    return _analyse(model.turned(rotation))


def _scaled(info: ModelInfo, model: ObjectModel, scale: tuple[float, float, float]) -> ModelInfo:
    """The info of ``model``, the model of ``info`` scaled by ``scale`` about its origin."""
    s = np.asarray(scale, dtype=float)
    cavity = info.cavity
    if cavity is not None:
        floor, rim = cavity.floor * s[2], cavity.rim * s[2]
        if rim - floor >= MIN_CAVITY_DEPTH:
            cavity = Cavity(floor, rim, cavity.low * s[:2], cavity.opening * s[:2])
        else:
            cavity = None
    top_polygon = info.top_polygon * s[:2]
    flat_top = info.flat_top and polygons.area(top_polygon) > 4e-4
    return ModelInfo(
        model=model,
        vertices=np.asarray(model.mesh.vertices, dtype=float),
        centroid=info.centroid * s,
        footprint=info.footprint * s[:2],
        top=info.top * s[2],
        top_polygon=top_polygon,
        flat_top=flat_top,
        corners=info.corners * s[:2] if flat_top else np.zeros((0, 2)),
        cavity=cavity,
    )


def _first_hits(mesh, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Distance along each ray to its first hit (inf where it hits nothing)."""
    locations, index_ray, _ = mesh.ray.intersects_location(origins, directions, multiple_hits=True)
    out = np.full(len(origins), np.inf)
    if len(index_ray):
        along = np.einsum("ij,ij->i", locations - origins[index_ray], directions[index_ray])
        for ray, value in zip(index_ray, along, strict=True):
            if 1e-6 < value < out[ray]:
                out[ray] = value
    return out


def _cross_section(mesh, centre: np.ndarray, height: float) -> np.ndarray | None:
    angles = np.linspace(0.0, 2 * np.pi, CAVITY_RAYS, endpoint=False)
    directions = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    origins = np.tile([centre[0], centre[1], height], (CAVITY_RAYS, 1))
    reach = _first_hits(mesh, origins, directions)
    if not np.all(np.isfinite(reach)):
        return None  # open to the side at this height: not a cavity
    return polygons.convex_hull(origins[:, :2] + directions[:, :2] * reach[:, None])


def _analyse(model: ObjectModel) -> ModelInfo:
    mesh = model.mesh
    vertices = np.asarray(mesh.vertices, dtype=float)
    top = float(vertices[:, 2].max())
    footprint = polygons.simplify(polygons.convex_hull(vertices[:, :2]))
    top_polygon = polygons.simplify(
        polygons.convex_hull(vertices[vertices[:, 2] >= top - TOP_BAND, :2])
    )
    probe = polygons.centroid(top_polygon)
    drop = _first_hits(
        mesh, np.array([[probe[0], probe[1], top + 0.05]]), np.array([[0.0, 0.0, -1.0]])
    )[0]
    hit_z = top + 0.05 - drop if np.isfinite(drop) else -np.inf
    flat_top = bool(hit_z >= top - 0.003 and polygons.area(top_polygon) > 4e-4)
    cavity = None
    centre = polygons.centroid(footprint)
    down = _first_hits(
        mesh, np.array([[centre[0], centre[1], top + 0.05]]), np.array([[0.0, 0.0, -1.0]])
    )[0]
    floor = top + 0.05 - down if np.isfinite(down) else -np.inf
    if np.isfinite(floor) and top - floor >= MIN_CAVITY_DEPTH:
        depth = top - floor
        low = _cross_section(mesh, centre, floor + max(0.25 * depth, 0.008))
        opening = _cross_section(mesh, centre, top - min(0.005, 0.2 * depth))
        if low is not None and opening is not None:
            cavity = Cavity(floor=float(floor), rim=top, low=low, opening=opening)
    corners = polygons.sharp_corners(top_polygon) if flat_top else np.zeros((0, 2))
    return ModelInfo(
        model=model,
        vertices=vertices,
        centroid=np.asarray(model.points, dtype=float).mean(axis=0),
        footprint=footprint,
        top=top,
        top_polygon=top_polygon,
        flat_top=flat_top,
        corners=corners,
        cavity=cavity,
    )
