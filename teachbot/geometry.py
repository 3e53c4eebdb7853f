"""Object models, poses, surface sampling, voxel downsampling and collision checks.

World frame: z up, gravity g = (0, 0, -1); the table is the plane z = 0.  A pose moves a
model's own points as ``R p + t``; quaternions are written ``[w, x, y, z]``.
"""

from __future__ import annotations

import importlib
import math
import os
import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from teachbot.errors import InputError, ModelLoadError
from teachbot.lazy_module import LazyModule
from teachbot.pointcloud import PCD_SUFFIX, hull_mesh, read_pcd

# The shape builders live in `teachbot.shapes` and are re-exported from here (`x as x`: the
# two this module does not call itself).
from teachbot.shapes import (
    bowl_mesh,
    box_mesh,
    cylinder_mesh,
    open_cup_mesh,
    plate_mesh,
)
from teachbot.shapes import open_box_mesh as open_box_mesh
from teachbot.shapes import revolved_mesh as revolved_mesh

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

trimesh = LazyModule("trimesh")

BUILTIN_PREFIX = "builtin:"
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".dae", ".off")
DEFAULT_LEAF = 0.03
# Dense sampling: one point per (2.5 mm)^2 of surface, as the reference clouds are sampled.
SURFACE_DENSITY = 1.0 / 0.0025**2
MIN_SURFACE_POINTS = 2_000
MAX_SURFACE_POINTS = 40_000
QUATERNION_NORM_TOLERANCE = 1e-3
# Voxel leaf range: below 1 cm every surface sample becomes its own voxel and a descriptor
# costs |P_k|·|P_l| ≈ 40,000² pairs (--leaf 1e-5 ran 92 s at 17 GB); above 50 cm an object
# is a single point.
MIN_LEAF = 0.01
MAX_LEAF = 0.5
# Objects are household-sized: a mesh whose largest extent is outside this range (m) is
# a unit mistake (millimetres, kilometres) or degenerate.
MIN_EXTENT = 1e-4
MAX_EXTENT = 100.0
# Mesh files are checked before they are parsed; both limits can be raised with the
# environment variables TEACHBOT_MAX_MESH_BYTES and TEACHBOT_MAX_MESH_FACES.
MAX_MESH_BYTES = 200 * 1024 * 1024
MAX_MESH_FACES = 2_000_000


# --------------------------------------------------------------------------- poses


def _as_finite_vector(values: object, size: int, what: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be {size} numbers, got {values!r}") from exc
    if array.shape != (size,):
        raise InputError(f"{what} must be {size} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{what} must be finite, got {array.tolist()}")
    return array


def validate_quaternion(values: object, what: str = "rotation") -> np.ndarray:
    """Return a unit quaternion ``[w, x, y, z]`` or raise `InputError`.

    A quaternion whose norm differs from 1 by more than 1e-3 is rejected (not silently
    normalised), since it is most likely a mistake in the file; small deviations are
    normalised away.
    """
    q = _as_finite_vector(values, 4, what)
    with np.errstate(over="ignore"):  # [1e200, ...]: the norm is inf, said below
        norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise InputError(f"{what} must be a unit quaternion [w, x, y, z], its norm is {norm:.6g}")
    return q / norm


@dataclass(frozen=True)
class Pose:
    """A rigid transform: translation (m) and unit quaternion ``[w, x, y, z]``."""

    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "translation", _as_finite_vector(self.translation, 3, "translation")
        )
        object.__setattr__(self, "rotation", validate_quaternion(self.rotation))

    @classmethod
    def identity(cls) -> Pose:
        return cls()

    @classmethod
    def from_matrix(cls, matrix: np.ndarray) -> Pose:
        """Pose from a 4x4 homogeneous matrix or a (rotation 3x3, translation) pair."""
        matrix = np.asarray(matrix, dtype=float)
        return cls.from_rotation_matrix(matrix[:3, :3], matrix[:3, 3])

    @classmethod
    def from_rotation_matrix(cls, rotation: np.ndarray, translation: Iterable[float]) -> Pose:
        from scipy.spatial.transform import Rotation

        quat = Rotation.from_matrix(np.asarray(rotation, dtype=float)).as_quat(scalar_first=True)
        return cls(np.asarray(translation, dtype=float), quat)

    @property
    def scipy_rotation(self) -> Rotation:
        from scipy.spatial.transform import Rotation

        return Rotation.from_quat(self.rotation, scalar_first=True)

    @property
    def rotation_matrix(self) -> np.ndarray:
        return self.scipy_rotation.as_matrix()

    @property
    def matrix(self) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = self.rotation_matrix
        out[:3, 3] = self.translation
        return out

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Move points (n, 3) by this pose: ``R p + t``."""
        return np.asarray(points) @ self.rotation_matrix.T + self.translation

    def compose(self, other: Pose) -> Pose:
        """The pose ``self ∘ other`` (apply ``other`` first)."""
        return Pose.from_matrix(self.matrix @ other.matrix)

    def inverse(self) -> Pose:
        rot_t = self.rotation_matrix.T
        return Pose.from_rotation_matrix(rot_t, -rot_t @ self.translation)

    def yaw(self) -> float:
        """Heading about gravity (rad): the first angle of the intrinsic z-y-x decomposition.

        Tilted by exactly 90° (a box on its side) the decomposition is degenerate: scipy
        sets the third angle to zero, which fixes the heading, and warns; not passed on.
        """
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Gimbal lock", category=UserWarning)
            return float(self.scipy_rotation.as_euler("ZYX")[0])

    def to_json(self) -> dict[str, list[float]]:
        return {"translation": self.translation.tolist(), "rotation": self.rotation.tolist()}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Pose):
            return NotImplemented
        return bool(
            np.allclose(self.translation, other.translation)
            and np.allclose(self.rotation_matrix, other.rotation_matrix)
        )

    __hash__ = None  # type: ignore[assignment]


def yaw_rotation(angle: float) -> np.ndarray:
    """Rotation matrix about the gravity (z) axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tilt_degrees(rotation: np.ndarray) -> np.ndarray:
    """Angle (degrees) between an object's own z axis, turned by ``rotation``, and world up.

    ``rotation``: a (3, 3) matrix or a stack (..., 3, 3); the result has the stack's shape.
    Objects are modelled upright (their base down, z up), so 0° stands, 90° lies on its side
    and 180° is upside down.
    """
    rotation = np.asarray(rotation, dtype=float)
    return np.degrees(np.arccos(np.clip(rotation[..., 2, 2], -1.0, 1.0)))


def check_leaf(leaf: object, what: str = "leaf") -> float:
    """``leaf`` as a float if it is a voxel size in [`MIN_LEAF`, `MAX_LEAF`] metres.

    Raises
    ------
    InputError
        Not a finite number in that range.
    """
    try:
        value = float(leaf)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number of metres, got {leaf!r}") from None
    if not (math.isfinite(value) and MIN_LEAF <= value <= MAX_LEAF):
        raise InputError(
            f"{what} must be between {MIN_LEAF:g} and {MAX_LEAF:g} m, got {leaf!r} "
            "(smaller voxels make every descriptor cost minutes and gigabytes)"
        )
    return value


# --------------------------------------------------------------------------- point clouds


def sample_surface(mesh: trimesh.Trimesh, count: int | None = None, seed: int = 0) -> np.ndarray:
    """Seeded area-weighted random samples of a mesh surface, shape (count, 3).

    With ``count=None`` the number follows the surface area (one point per 2.5 mm square,
    clipped to [2 000, 40 000]).
    """
    if count is None:
        count = int(np.clip(mesh.area * SURFACE_DENSITY, MIN_SURFACE_POINTS, MAX_SURFACE_POINTS))
    if count < 1:
        raise ValueError("count must be at least 1")
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(points, dtype=float)


def voxel_downsample(points: np.ndarray, leaf: float = DEFAULT_LEAF) -> np.ndarray:
    """Downsample with PCL VoxelGrid semantics: the centroid of each occupied voxel.

    Voxels are aligned to the origin (index ``floor(p / leaf)``), computed in float32 as PCL
    does, and the output is ordered as PCL orders it (by voxel index, x fastest).

    Parameters
    ----------
    points : (n, 3) array
    leaf : float
        Voxel edge length in metres.

    Returns
    -------
    (m, 3) float64 array of voxel centroids.
    """
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"expected a non-empty (n, 3) point cloud, got shape {points.shape}")
    if not leaf > 0:
        raise ValueError(f"leaf must be positive, got {leaf}")
    pts32 = points.astype(np.float32)
    inverse_leaf = np.float32(1.0) / np.float32(leaf)
    ijk = np.floor(pts32 * inverse_leaf).astype(np.int64)
    ijk -= ijk.min(axis=0)
    dims = ijk.max(axis=0) + 1
    index = ijk[:, 0] + ijk[:, 1] * dims[0] + ijk[:, 2] * dims[0] * dims[1]
    order = np.argsort(index, kind="stable")
    sorted_index = index[order]
    starts = np.flatnonzero(np.r_[True, sorted_index[1:] != sorted_index[:-1]])
    sums = np.add.reduceat(pts32[order].astype(np.float64), starts, axis=0)
    counts = np.diff(np.r_[starts, len(order)])
    return (sums / counts[:, None]).astype(np.float32).astype(np.float64)


# --------------------------------------------------------------------------- object models


@dataclass(eq=False)
class ObjectModel:
    """A rigid object: its mesh, dense surface samples, and cached derived data.

    Attributes
    ----------
    name : str
        The spec it was loaded from (``builtin:NAME`` or a file path) or a given name.
    mesh : trimesh.Trimesh
        Triangle mesh in the model's own frame (metres).
    points : (n, 3) ndarray
        Dense surface samples in the model frame.
    """

    name: str
    mesh: trimesh.Trimesh
    points: np.ndarray
    _downsampled: dict[float, np.ndarray] = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @classmethod
    def from_mesh(cls, name: str, mesh: trimesh.Trimesh, seed: int = 0) -> ObjectModel:
        if len(mesh.faces) == 0:
            raise ModelLoadError(f"{name}: the mesh has no faces")
        if not np.all(np.isfinite(mesh.vertices)):
            raise ModelLoadError(f"{name}: the mesh has non-finite vertices")
        check_mesh_shape(name, mesh)
        return cls(name=name, mesh=mesh, points=sample_surface(mesh, seed=seed))

    @classmethod
    def from_points(cls, name: str, points: np.ndarray) -> ObjectModel:
        """A model whose surface is a point cloud: its points as given, its convex hull as mesh.

        The descriptor uses the points; collision checks and placement use the hull, which
        fills concave parts (a bowl's hollow) in.
        """
        points = np.asarray(points, dtype=float)
        return cls(name=name, mesh=hull_mesh(points, name), points=points)

    def turned(self, rotation: np.ndarray, lift: float = 0.0) -> ObjectModel:
        """This model turned by the (3, 3) ``rotation`` about its origin, then ``lift`` up."""
        shift = np.array([0.0, 0.0, lift])
        vertices = self.mesh.vertices @ np.asarray(rotation, dtype=float).T + shift
        mesh = trimesh.Trimesh(vertices, self.mesh.faces, process=False)
        return ObjectModel(name=self.name, mesh=mesh, points=self.points @ rotation.T + shift)

    def resting_turned(self, rotation: np.ndarray) -> ObjectModel:
        """`turned`, then on the table (its lowest point at z = 0): a reference as it lies or
        leans in a scene (``rotation``: its tilt), for searches that stand it at the origin."""
        lowest = float((self.mesh.vertices @ np.asarray(rotation, dtype=float)[2]).min())
        return self.turned(rotation, -lowest)

    def downsampled(self, leaf: float = DEFAULT_LEAF) -> np.ndarray:
        """Voxel-downsampled surface points for the descriptor (cached per leaf size).

        Raises
        ------
        InputError
            ``leaf`` outside [`MIN_LEAF`, `MAX_LEAF`] (see `check_leaf`).
        """
        key = round(check_leaf(leaf), 9)
        with self._lock:
            if key not in self._downsampled:
                self._downsampled[key] = voxel_downsample(self.points, key)
            return self._downsampled[key]

    @cached_property
    def bvh(self):  # -> fcl.BVHModel; built once per model, reused by every check
        import fcl

        model = fcl.BVHModel()
        vertices = np.ascontiguousarray(self.mesh.vertices, dtype=np.float64)
        faces = np.ascontiguousarray(self.mesh.faces, dtype=np.int32)
        model.beginModel(len(vertices), len(faces))
        model.addSubModel(vertices, faces)
        model.endModel()
        return model

    @cached_property
    def surface_tree(self):  # -> scipy.spatial.cKDTree of `points`; built once per model
        from scipy.spatial import cKDTree

        return cKDTree(self.points)

    @property
    def extents(self) -> np.ndarray:
        """Axis-aligned size of the mesh in its own frame (m)."""
        return np.asarray(self.mesh.extents, dtype=float)

    @property
    def bounds(self) -> np.ndarray:
        return np.asarray(self.mesh.bounds, dtype=float)


def check_mesh_shape(name: str, mesh: trimesh.Trimesh) -> None:
    """Refuse a mesh with no surface or of no household size (see `MIN_EXTENT`).

    Raises
    ------
    ModelLoadError
        Zero area (all vertices equal, or every face degenerate), or a largest extent
        outside [`MIN_EXTENT`, `MAX_EXTENT`] metres.
    """
    extent = float(np.max(np.ptp(np.asarray(mesh.vertices, dtype=float), axis=0)))
    if not MIN_EXTENT <= extent <= MAX_EXTENT:
        raise ModelLoadError(
            f"{name}: the mesh is {extent:.3g} m across; objects must be between "
            f"{MIN_EXTENT:g} and {MAX_EXTENT:g} m (is it in metres?)"
        )
    area = float(mesh.area)
    if not (math.isfinite(area) and area > 0):
        raise ModelLoadError(f"{name}: the mesh has no surface (every triangle is degenerate)")


# Built-in models: name -> factory returning a trimesh.Trimesh.  The household library in
# `teachbot.datasets.objects` adds its models here when it is imported; `load_model`
# imports it on demand so that every `builtin:NAME` resolves from anywhere.
_BUILTIN_FACTORIES: dict[str, Callable[[], trimesh.Trimesh]] = {}
_BUILTIN_PLUGINS = ("teachbot.datasets.objects",)
_MODEL_CACHE: dict[tuple[str, int], ObjectModel] = {}
_MODEL_CACHE_LOCK = threading.Lock()
# Parametric built-ins (``builtin:FAMILY@PARAMS``, instances of a family): resolved by the
# plugins' resolvers and cached in a bounded LRU, since a dataset may hold thousands.
INSTANCE_SEPARATOR = "@"
_BUILTIN_RESOLVERS: list[Callable[[str, int], ObjectModel | None]] = []
_INSTANCE_CACHE: OrderedDict[tuple[str, int], ObjectModel] = OrderedDict()
INSTANCE_CACHE_SIZE = 512


def register_builtin(name: str, factory: Callable[[], trimesh.Trimesh]) -> None:
    """Make ``builtin:NAME`` resolve to the mesh that ``factory()`` builds."""
    _BUILTIN_FACTORIES[name] = factory


def register_builtin_resolver(resolver: Callable[[str, int], ObjectModel | None]) -> None:
    """Resolve parametric names ``builtin:FAMILY@PARAMS``: ``resolver(name, seed)`` returns
    the model, or ``None`` when the name is not its own (it raises `ModelLoadError` for a
    name of its own with bad parameters)."""
    if resolver not in _BUILTIN_RESOLVERS:
        _BUILTIN_RESOLVERS.append(resolver)


def builtin_names() -> list[str]:
    """Every built-in model name, sorted."""
    _load_builtin_plugins()
    return sorted(_BUILTIN_FACTORIES)


def _load_builtin_plugins() -> None:
    for module in _BUILTIN_PLUGINS:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise


def load_model(spec: str | Path, base_dir: str | Path | None = None, seed: int = 0) -> ObjectModel:
    """Load an object model from a mesh file or a built-in name.

    Parameters
    ----------
    spec : str or Path
        ``builtin:NAME``, a path to a mesh file (OBJ, STL, PLY, GLB, DAE, OFF) or to a PCD
        point cloud (`ObjectModel.from_points`: its points, and its convex hull as mesh).
    base_dir : path, optional
        Directory that relative paths are resolved against (a scene file's folder).
    seed : int
        Seed of the surface sampling.

    Returns
    -------
    ObjectModel
        Cached: loading the same spec twice returns the same object.

    Raises
    ------
    ModelLoadError
        Unknown built-in name, missing or unreadable file, empty or non-finite mesh.
    """
    spec_str = str(spec)
    if spec_str.startswith(BUILTIN_PREFIX):
        key = spec_str
    else:
        path = Path(spec_str)
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        try:
            key = str(path.resolve())
        except (OSError, ValueError, RuntimeError) as exc:  # too long, NUL byte, symlink loop
            raise ModelLoadError(f"{spec_str[:200]}: unusable mesh path ({exc})") from None
    instance = spec_str.startswith(BUILTIN_PREFIX) and INSTANCE_SEPARATOR in spec_str
    cache = _INSTANCE_CACHE if instance else _MODEL_CACHE
    with _MODEL_CACHE_LOCK:
        cached = cache.get((key, seed))
        if cached is not None and instance:
            _INSTANCE_CACHE.move_to_end((key, seed))
    if cached is not None:
        return cached
    if instance:
        model = _builtin_instance(spec_str[len(BUILTIN_PREFIX) :], seed)
    elif spec_str.startswith(BUILTIN_PREFIX):
        model = ObjectModel.from_mesh(
            spec_str, _builtin_mesh(spec_str[len(BUILTIN_PREFIX) :]), seed
        )
    elif Path(key).suffix.lower() == PCD_SUFFIX:
        model = ObjectModel.from_points(spec_str, read_pcd(key))
    else:
        model = ObjectModel.from_mesh(spec_str, _read_mesh(Path(key)), seed)
    with _MODEL_CACHE_LOCK:
        model = cache.setdefault((key, seed), model)
        if instance:
            while len(_INSTANCE_CACHE) > INSTANCE_CACHE_SIZE:
                _INSTANCE_CACHE.popitem(last=False)
        return model


def _builtin_instance(name: str, seed: int) -> ObjectModel:
    _load_builtin_plugins()
    for resolver in _BUILTIN_RESOLVERS:
        model = resolver(name, seed)
        if model is not None:
            return model
    raise ModelLoadError(f"unknown built-in model '{name}' (no family resolves it)")


def _builtin_mesh(name: str) -> trimesh.Trimesh:
    if name not in _BUILTIN_FACTORIES:
        _load_builtin_plugins()
    if name not in _BUILTIN_FACTORIES:
        known = ", ".join(sorted(_BUILTIN_FACTORIES))
        raise ModelLoadError(f"unknown built-in model '{name}' (known: {known})")
    return _BUILTIN_FACTORIES[name]()


def _limit(variable: str, default: int) -> int:
    value = os.environ.get(variable)
    if not value:
        return default
    try:
        return max(1, int(value))
    except ValueError:
        raise InputError(f"{variable} must be a whole number, got {value!r}") from None


def _read_mesh(path: Path) -> trimesh.Trimesh:
    try:
        found = path.is_file()
    except OSError as exc:
        raise ModelLoadError(f"{path}: unusable mesh path ({exc.strerror or exc})") from None
    if not found:
        raise ModelLoadError(f"{path}: mesh file not found")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ModelLoadError(
            f"{path}: unsupported mesh format '{path.suffix}' "
            f"(use one of {', '.join(MESH_SUFFIXES)}, or {PCD_SUFFIX} for a point cloud)"
        )
    from teachbot.mesh_files import check_mesh_file

    max_faces = _limit("TEACHBOT_MAX_MESH_FACES", MAX_MESH_FACES)
    check_mesh_file(path, _limit("TEACHBOT_MAX_MESH_BYTES", MAX_MESH_BYTES), max_faces)
    try:
        # trimesh warns (on stderr) about values it cannot cast in absurd files; the checks
        # below report such a mesh in one line instead.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds for broken files
        raise ModelLoadError(f"{path}: cannot read mesh ({type(exc).__name__}: {exc})") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ModelLoadError(f"{path}: the file holds no triangles")
    if len(loaded.faces) > max_faces:  # formats whose face count is not read beforehand
        raise ModelLoadError(
            f"{path}: {len(loaded.faces)} triangles (at most {max_faces}; "
            "TEACHBOT_MAX_MESH_FACES raises the limit)"
        )
    return loaded


# --------------------------------------------------------------------------- simple shapes

# The builders live in `teachbot.shapes`; a few are built-in models.
for _name, _factory in {
    "box": lambda: box_mesh((0.20, 0.15, 0.10)),
    "cylinder": lambda: cylinder_mesh(0.04, 0.12),
    "open_cup": lambda: open_cup_mesh(0.04, 0.10),
    "bowl": lambda: bowl_mesh(0.08, 0.07),
    "plate": lambda: plate_mesh(0.12),
}.items():
    register_builtin(_name, _factory)


# --------------------------------------------------------------------------- collisions


def _fcl_object(model: ObjectModel, pose: Pose):
    import fcl

    return fcl.CollisionObject(model.bvh, fcl.Transform(pose.rotation_matrix, pose.translation))


def in_collision(model_a: ObjectModel, pose_a: Pose, model_b: ObjectModel, pose_b: Pose) -> bool:
    """True when the two posed meshes intersect (surface contact counts as collision)."""
    import fcl

    request = fcl.CollisionRequest()
    result = fcl.CollisionResult()
    return (
        fcl.collide(_fcl_object(model_a, pose_a), _fcl_object(model_b, pose_b), request, result) > 0
    )


def distance(model_a: ObjectModel, pose_a: Pose, model_b: ObjectModel, pose_b: Pose) -> float:
    """Minimum distance between the two posed meshes (m); 0 or less when they intersect."""
    import fcl

    request = fcl.DistanceRequest()
    result = fcl.DistanceResult()
    return float(
        fcl.distance(_fcl_object(model_a, pose_a), _fcl_object(model_b, pose_b), request, result)
    )


def min_height(model: ObjectModel, pose: Pose) -> float:
    """Lowest z of the posed mesh (m); 0 means resting on the table plane."""
    return float(pose.apply(model.mesh.vertices)[:, 2].min())
