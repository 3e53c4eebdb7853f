"""Importer for the Freiburg Spatial Relations dataset layout.

A Freiburg dataset folder holds::

    objects/NAME.obj                 object models (meshes, metres); NAME is the object's name
    scenes.txt                       one header line, then one scene a line (below)
    labels.tsv                       one header line, then  scene<TAB>label
    cross_validation_splits/         split{i}_train.txt, split{i}_test.txt (optional)

A ``scenes.txt`` row is ``name;translation;rotation;base rotation``, fields separated by
semicolons, numbers inside a field by commas (or spaces):

* ``name`` names the two objects and the scene: ``REFERENCE_OBJECT_ID`` (or with ``__`` or
  ``-`` between the parts), where REFERENCE and OBJECT are names of files in ``objects/``;
  ``ID`` is optional.  The longest object names that fit are taken, and a name that could be
  read two ways is an error.
* ``translation`` ``x,y,z``: the object's position in the reference object's frame (metres).
* ``rotation`` ``w,x,y,z``: unit quaternion, the object's orientation in the reference's frame.
* ``base rotation`` ``w,x,y,z``: unit quaternion, the reference's orientation relative to
  gravity (world z up).

Imported scenes stand the reference on the table: its lowest point at z = 0.  Every row, label
and split line is checked before anything is returned; a broken one raises `InputError` naming
the file and line.  Files are only parsed, never executed.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from teachbot.datasets.layout import SPLITS_DIR, Dataset, read_labels, read_splits
from teachbot.errors import InputError
from teachbot.geometry import Pose, load_model
from teachbot.scene import Placement, Scene

SCENES_FILE = "scenes.txt"
OBJECTS_DIR = "objects"
SEPARATORS = ("__", "_", "-")
SOURCE = "freiburg"


def _numbers(text: str, count: int, where: str, what: str) -> np.ndarray:
    parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
    if len(parts) != count:
        raise InputError(f"{where}: {what} must be {count} numbers, got {text.strip()!r}")
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        raise InputError(f"{where}: {what} must be numbers, got {text.strip()!r}") from None
    if not np.all(np.isfinite(values)):
        raise InputError(f"{where}: {what} must be finite, got {text.strip()!r}")
    return values


def _quaternion(text: str, where: str, what: str) -> np.ndarray:
    values = _numbers(text, 4, where, what)
    norm = float(np.linalg.norm(values))
    if abs(norm - 1.0) > 1e-3:
        raise InputError(
            f"{where}: {what} must be a unit quaternion w,x,y,z (its norm is {norm:.6g})"
        )
    return values / norm


def split_scene_name(name: str, objects: set[str]) -> tuple[str, str]:
    """(reference, object) named by a scene name ``REFERENCE_OBJECT[_ID]``.

    Raises
    ------
    ValueError
        No reading, or more than one, fits the known object names.
    """
    readings = set()
    for ref in objects:
        for sep in SEPARATORS:
            if not name.startswith(ref + sep):
                continue
            rest = name[len(ref) + len(sep) :]
            for obj in objects:
                if rest == obj or any(rest.startswith(obj + s) for s in SEPARATORS):
                    readings.add((ref, obj))
    if not readings:
        raise ValueError(f"scene name {name!r} does not name two objects of {OBJECTS_DIR}/")
    if len(readings) > 1:
        # Prefer the reading that uses the longest names; refuse a true tie.
        best = max(len(r) + len(o) for r, o in readings)
        readings = {(r, o) for r, o in readings if len(r) + len(o) == best}
        if len(readings) > 1:
            options = ", ".join(f"{r} + {o}" for r, o in sorted(readings))
            raise ValueError(f"scene name {name!r} is ambiguous ({options})")
    return readings.pop()


def _read_rows(path: Path, objects: set[str]) -> list[tuple[str, str, str, Pose, Pose, int]]:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    if not lines:
        raise InputError(f"{path}: empty file (expected a header line)")
    rows, seen = [], set()
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        where = f"{path}:{number}"
        fields = line.split(";")
        if len(fields) != 4:
            raise InputError(
                f"{where}: expected 4 ';'-separated fields "
                f"(name;translation;rotation;base rotation), got {len(fields)}"
            )
        name = fields[0].strip()
        if not name:
            raise InputError(f"{where}: empty scene name")
        if name in seen:
            raise InputError(f"{where}: scene {name!r} is listed twice")
        seen.add(name)
        try:
            ref, obj = split_scene_name(name, objects)
        except ValueError as exc:
            raise InputError(f"{where}: {exc}") from None
        translation = _numbers(fields[1], 3, where, "translation")
        rotation = _quaternion(fields[2], where, "rotation")
        base = _quaternion(fields[3], where, "base rotation")
        rows.append((name, ref, obj, Pose(translation, rotation), Pose(np.zeros(3), base), number))
    return rows


def import_freiburg(directory: str | Path) -> Dataset:
    """Read a Freiburg-layout dataset folder into a `Dataset` (see the module docstring).

    Returns
    -------
    Dataset
        One scene per labelled row, models referring to ``objects/NAME.obj``; the splits when
        the folder has them.

    Raises
    ------
    InputError
        Missing files, malformed rows (file and line named), unreadable meshes, labels or
        splits naming unknown scenes.
    """
    root = Path(directory)
    if not root.is_dir():
        raise InputError(f"{root}: dataset folder not found")
    object_dir = root / OBJECTS_DIR
    meshes = {p.stem: p for p in sorted(object_dir.glob("*.obj"))} if object_dir.is_dir() else {}
    if not meshes:
        raise InputError(f"{object_dir}: no object models (*.obj) found")
    rows = _read_rows(root / SCENES_FILE, set(meshes))
    labels_path = root / "labels.tsv"
    labels = {
        name: (relation, number)
        for number, (name, relation, _) in enumerate(read_labels(labels_path), 2)
    }
    by_name = {row[0]: row for row in rows}
    for name in labels:
        if name not in by_name:
            raise InputError(f"{labels_path}: scene {name!r} is not in {SCENES_FILE}")
    for name, *_rest, number in rows:
        if name not in labels:
            raise InputError(
                f"{root / SCENES_FILE}:{number}: scene {name!r} has no label in labels.tsv"
            )
    models = {}
    for stem in {r[1] for r in rows} | {r[2] for r in rows}:
        models[stem] = load_model(meshes[stem])  # raises ModelLoadError naming the file
    scenes = []
    for name, ref, obj, relative, base, _ in rows:
        lowest = float((models[ref].mesh.vertices @ base.rotation_matrix.T)[:, 2].min())
        reference_pose = Pose(np.array([0.0, 0.0, -lowest]), base.rotation)
        scenes.append(
            Scene(
                name=name,
                reference=Placement(f"{OBJECTS_DIR}/{meshes[ref].name}", reference_pose),
                object=Placement(
                    f"{OBJECTS_DIR}/{meshes[obj].name}", reference_pose.compose(relative)
                ),
                relation=labels[name][0],
                source=SOURCE,
                base_dir=root.resolve(),
            )
        )
    splits = read_splits(root / SPLITS_DIR, set(by_name))
    return Dataset(scenes, [False] * len(scenes), splits, root)
