"""A scene (two posed objects) and the ``teachbot-scene/1`` file format (DESIGN.md §3).

Both poses are in the world frame (z up, the table is z = 0).  The reference object is k,
the other object l.  The descriptor sees the object models' voxel-downsampled clouds moved
by their poses; it is invariant to translating the scene and rotating it about gravity.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET, Preset, describe
from teachbot.errors import InputError, SceneFormatError
from teachbot.geometry import (
    DEFAULT_LEAF,
    ObjectModel,
    Pose,
    load_model,
    tilt_degrees,
    yaw_rotation,
)

FORMAT = "teachbot-scene/1"
# Poses are in metres on a table: anything farther than this from the origin is a mistake
# (a translation of 1e308 overflowed and stored a descriptor of zeros).
MAX_COORDINATE = 100.0
MAX_SCENE_BYTES = 1024 * 1024  # a scene file is a few hundred bytes
MAX_MODEL_SPEC = 4096  # characters of a model spec (PATH_MAX on Linux)
# A scene file from someone else should not make teachbot read files outside its folder
# without saying so: `teachbot --allow-outside-meshes` (or this variable = 1) allows it.
ALLOW_OUTSIDE_ENV = "TEACHBOT_ALLOW_OUTSIDE_MESHES"
_allow_outside_meshes = False


def allow_outside_meshes(allowed: bool = True) -> None:
    """Let scene files name meshes outside their own folder, for this process."""
    global _allow_outside_meshes
    _allow_outside_meshes = bool(allowed)


def outside_meshes_allowed() -> bool:
    """Whether scene files may name meshes outside their folder (option or environment)."""
    return _allow_outside_meshes or os.environ.get(ALLOW_OUTSIDE_ENV, "") in ("1", "yes", "true")


@dataclass(frozen=True)
class Placement:
    """One object of a scene: its model spec (``builtin:NAME`` or a mesh path) and world pose."""

    model: str
    pose: Pose = field(default_factory=Pose)


@dataclass
class Scene:
    """Two posed objects: the reference object k and the object l.

    Attributes
    ----------
    name : str
    reference, object : Placement
    relation : str or None
        The relation the scene shows, when known.
    source : str or None
        Where the scene came from (a dataset, a teacher, a session).
    base_dir : Path or None
        Folder that relative mesh paths are resolved against (the scene file's folder).
    """

    name: str
    reference: Placement
    object: Placement
    relation: str | None = None
    source: str | None = None
    base_dir: Path | None = None

    def reference_model(self) -> ObjectModel:
        return load_model(self.reference.model, self.base_dir)

    def object_model(self) -> ObjectModel:
        return load_model(self.object.model, self.base_dir)

    def relative_pose(self) -> Pose:
        """Pose of l relative to the gravity-aligned frame of k.

        That frame sits at k's origin with k's heading about gravity but no tilt, so the
        relative pose keeps the direction of gravity: it is what the relation depends on.
        """
        frame = Pose.from_rotation_matrix(
            yaw_rotation(self.reference.pose.yaw()), self.reference.pose.translation
        )
        return frame.inverse().compose(self.object.pose)

    def object_tilt(self) -> float:
        """The object's tilt from upright (degrees; `teachbot.geometry.tilt_degrees`)."""
        return float(tilt_degrees(self.object.pose.rotation_matrix))

    def clouds(self, leaf: float = DEFAULT_LEAF) -> tuple[np.ndarray, np.ndarray]:
        """Downsampled (reference, object) clouds moved by their world poses."""
        ref = self.reference.pose.apply(self.reference_model().downsampled(leaf))
        obj = self.object.pose.apply(self.object_model().downsampled(leaf))
        return ref, obj

    def descriptor(
        self, preset: str | Preset = DEFAULT_PRESET, leaf: float = DEFAULT_LEAF
    ) -> np.ndarray:
        """The scene's relation descriptor f(s)."""
        return describe(*self.clouds(leaf), preset=preset)

    def to_json(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "reference": {"model": self.reference.model, **self.reference.pose.to_json()},
            "object": {"model": self.object.model, **self.object.pose.to_json()},
        }
        if self.relation is not None:
            data["relation"] = self.relation
        if self.source is not None:
            data["source"] = self.source
        return data


# --------------------------------------------------------------------------- reading


def _field(data: dict, key: str, path: object, where: str = "") -> Any:
    name = f"{where}{key}"
    if key not in data:
        raise SceneFormatError(path, name, "missing")
    return data[key]


def _numbers(value: Any, size: int, path: object, name: str) -> list[float]:
    if not isinstance(value, list) or len(value) != size:
        raise SceneFormatError(path, name, f"must be a list of {size} numbers, got {value!r}")
    out = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float):
            raise SceneFormatError(path, name, f"must hold numbers only, got {item!r}")
        if not math.isfinite(item):
            raise SceneFormatError(path, name, f"must be finite, got {item!r}")
        out.append(float(item))
    return out


def _placement(
    data: Any,
    key: str,
    path: object,
    base_dir: Path | None,
    check_model: bool,
    mesh_root: Path | None = None,
) -> Placement:
    if not isinstance(data, dict):
        raise SceneFormatError(
            path, key, "must be an object with 'model', 'translation', 'rotation'"
        )
    model = _field(data, "model", path, f"{key}.")
    if not isinstance(model, str) or not model or len(model) > MAX_MODEL_SPEC:
        raise SceneFormatError(
            path,
            f"{key}.model",
            f"must be a non-empty string of at most {MAX_MODEL_SPEC} characters",
        )
    translation = _numbers(data.get("translation", [0.0, 0.0, 0.0]), 3, path, f"{key}.translation")
    if any(abs(v) > MAX_COORDINATE for v in translation):
        raise SceneFormatError(
            path,
            f"{key}.translation",
            f"must be within {MAX_COORDINATE:g} m of the origin, got {translation}",
        )
    rotation = _numbers(_field(data, "rotation", path, f"{key}."), 4, path, f"{key}.rotation")
    norm = math.sqrt(sum(v * v for v in rotation))
    try:
        pose = Pose(np.array(translation), np.array(rotation))
    except InputError:
        raise SceneFormatError(
            path,
            f"{key}.rotation",
            f"must be a unit quaternion [w, x, y, z], its norm is {norm:.6g}",
        ) from None
    if check_model and not model.startswith("builtin:"):
        mesh_path = (
            Path(model) if base_dir is None or Path(model).is_absolute() else base_dir / model
        )
        root = mesh_root if mesh_root is not None else base_dir
        try:
            if root is not None and not outside_meshes_allowed():
                _check_inside(mesh_path, Path(root), path, f"{key}.model")
            found = mesh_path.is_file()
        except (OSError, ValueError) as exc:  # a name too long, a NUL byte
            raise SceneFormatError(path, f"{key}.model", f"unusable path ({exc})") from None
        if not found:
            raise SceneFormatError(path, f"{key}.model", f"mesh file not found: {mesh_path}")
    return Placement(model, pose)


def _check_inside(mesh_path: Path, base_dir: Path, path: object, name: str) -> None:
    folder = base_dir.resolve()
    if not mesh_path.resolve().is_relative_to(folder):
        raise SceneFormatError(
            path,
            name,
            f"the mesh {mesh_path} is outside the scene's folder {folder}; "
            "teachbot --allow-outside-meshes reads it anyway",
        )


def scene_from_json(
    data: Any,
    path: object = "<scene>",
    base_dir: Path | None = None,
    check_models: bool = True,
    mesh_root: Path | None = None,
) -> Scene:
    """Build a `Scene` from parsed JSON, validating every field.

    With ``check_models``, mesh files must exist and lie inside ``mesh_root`` (default
    ``base_dir``, the scene file's folder) unless `outside_meshes_allowed`.

    Raises
    ------
    SceneFormatError
        Naming ``path`` and the offending field.
    """
    if not isinstance(data, dict):
        raise SceneFormatError(path, None, "a scene file must hold a JSON object")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise SceneFormatError(path, "format", f"expected '{FORMAT}', got {fmt!r}")
    name = data.get("name", Path(str(path)).stem)
    if not isinstance(name, str) or not name:
        raise SceneFormatError(path, "name", "must be a non-empty string")
    optional = {}
    for key in ("relation", "source"):
        value = data.get(key)
        if value is not None and not isinstance(value, str):
            raise SceneFormatError(path, key, "must be a string")
        optional[key] = value
    return Scene(
        name=name,
        reference=_placement(
            _field(data, "reference", path), "reference", path, base_dir, check_models, mesh_root
        ),
        object=_placement(
            _field(data, "object", path), "object", path, base_dir, check_models, mesh_root
        ),
        base_dir=base_dir,
        **optional,
    )


def load_scene(path: str | Path, mesh_root: str | Path | None = None) -> Scene:
    """Read a ``teachbot-scene/1`` JSON file.

    Its mesh files must lie inside ``mesh_root`` (default: the file's folder; a dataset
    passes its root, whose scenes name ``../objects/…``) unless `outside_meshes_allowed`.

    Raises
    ------
    SceneFormatError
        The file is missing, not JSON, or a field is invalid; the message names file and field.
    """
    path = Path(path)
    if path.exists() and not path.is_file():  # a folder, or a FIFO that would block forever
        raise SceneFormatError(path, None, "not a regular file")
    if path.is_file() and path.stat().st_size > MAX_SCENE_BYTES:
        raise SceneFormatError(path, None, f"larger than {MAX_SCENE_BYTES // 1024} KB")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneFormatError(path, None, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneFormatError(path, None, f"cannot read ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneFormatError(
            path, None, f"not valid JSON (line {exc.lineno}: {exc.msg})"
        ) from None
    except (ValueError, RecursionError) as exc:  # nesting too deep, a 5,000-digit integer
        raise SceneFormatError(path, None, f"not a scene file ({type(exc).__name__})") from None
    root = None if mesh_root is None else Path(mesh_root)
    return scene_from_json(data, path, path.resolve().parent, mesh_root=root)


def load_scene_paths(paths: Sequence[str | Path]) -> list[Scene]:
    """Scenes from files and folders (each folder's ``*.json`` files, sorted).

    Every path is taken whole: spaces are part of the name.

    Raises
    ------
    InputError
        A path does not exist, or a folder holds no ``.json`` file.
    SceneFormatError
        A scene file is invalid.
    """
    files: list[Path] = []
    for given in paths:
        path = Path(given).expanduser()
        if path.is_dir():
            found = sorted(path.glob("*.json"))
            if not found:
                raise InputError(f"no .json scene files in {path}")
            files.extend(found)
        elif path.is_file():
            files.append(path)
        else:
            raise InputError(f"no such file or folder: {path}")
    return [load_scene(path) for path in files]


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write a scene file; mesh paths are written as given in the scene."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(scene.to_json(), indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path
