"""Importer for the Freiburg Spatial Relations dataset, in both of its pose-file formats.

A Freiburg dataset folder holds::

    objects/NAME.{obj,ply,stl,pcd}   object models (metres); NAME is the object's name
    a pose file                      one scene a line (two formats, below)
    labels.tsv                       scene<TAB>label (a header line 'scene<TAB>label', or none)
    cross_validation_splits/         split{i}_train.txt, split{i}_test.txt (optional)

**The authors' pose file** (released with their code, e.g. ``simtrack_with_unit_gravity.txt``;
no header)::

    tea1_tea2_0: -0.012, 0.0041, 0.075; 0.999, 0.01, -0.042, -0.013 ;
    tea1_tea2_2: 0.021, -0.0025, 0.155; 0.70, 0.71, -0.04, 0.052 ;0.707107, 0.707107, 0, 0  ;

``NAME: translation; rotation; [base rotation] ;`` where NAME is ``REFERENCE_OBJECT_INDEX``
(object names hold letters and digits, never ``_``), the translation ``x, y, z`` (m) and
rotation ``w, x, y, z`` place the object, and the optional third field is the rotation
``w, x, y, z`` that brings the reference's model into the gravity frame.  As in the authors'
code (``Utils::transformBaseToGravity``) the third field counts only when it is longer than 5
characters; a blank one means no base rotation.  (Their code also skips a field of 100 or
more characters; teachbot refuses such a field rather than silently ignoring it, and refuses
a non-blank field of 5 characters or fewer, which cannot hold four numbers.)

**``scenes.txt``** (the dataset's own file): a header line, then
``name;translation;rotation;base rotation`` with the same three quantities, the base rotation
may be empty; ``name`` is ``REFERENCE_OBJECT_ID`` (or with ``__`` or ``-`` between the parts),
read with the longest object names that fit; a name that could be read two ways is an error.

How the poses are used (both formats, as both of the authors' codes do: the IROS 2017 C++ code
and the follow-up's Python loader): the base rotation R_b turns the reference's cloud about
its model origin, and the translation t and rotation R place the object's cloud in that same
frame, *not* turned by R_b; the descriptor is computed from ``R_b p`` and ``R q + t``.  In
teachbot's scene format both poses are world poses on a table, so the imported scene is that
frame lifted by h along z so that the reference's lowest point lies on the table (z = 0):
reference pose (0, 0, h) with rotation R_b, object pose t + (0, 0, h) with rotation R.  The
descriptor is invariant to that lift.

Models: ``objects/NAME.obj``, ``.ply``, ``.stl`` or ``.pcd`` (in that order of preference when
an object has several).  A PCD model is a point cloud (`teachbot.pointcloud.read_pcd`); its
points are what the descriptor sees and its convex hull is the mesh for collision checks and
placement (`FreiburgImport.point_cloud_models` lists them).

Every line of the pose file, the labels and the splits is checked before anything is
returned; a broken one raises `InputError` naming the file and line.  Files are only parsed,
never executed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from teachbot.datasets.layout import SPLITS_DIR, Dataset, read_labels, read_splits
from teachbot.errors import InputError
from teachbot.geometry import Pose, load_model, validate_quaternion
from teachbot.scene import Placement, Scene

SCENES_FILE = "scenes.txt"
LABELS_FILE = "labels.tsv"
OBJECTS_DIR = "objects"
MODEL_SUFFIXES = (".obj", ".ply", ".stl", ".pcd")
SEPARATORS = ("__", "_", "-")
SOURCE = "freiburg"
AUTHORS_FORMAT = "authors"
TABLE_FORMAT = "scenes.txt"
# The authors' code uses field 3 only when 5 < its length < 100 (characters, spaces included).
BASE_FIELD_MIN_CHARS = 6
BASE_FIELD_MAX_CHARS = 99
MAX_FILE_BYTES = 64 * 1024**2
MAX_TRANSLATION = 10.0  # m; the two objects of a scene are within reach of one arm
_OBJECT_NAME = r"[A-Za-z0-9]+"
_AUTHORS_NAME = re.compile(rf"({_OBJECT_NAME})_({_OBJECT_NAME})_(\d+)")
_AUTHORS_LINE = re.compile(rf"\s*{_OBJECT_NAME}_{_OBJECT_NAME}_\d+\s*:[^:]*;")


@dataclass(frozen=True)
class PoseRow:
    """One scene of a pose file: the two objects, the object's pose, the base rotation."""

    name: str
    reference: str
    object: str
    translation: np.ndarray
    rotation: np.ndarray
    base_rotation: np.ndarray | None
    line: int


@dataclass(frozen=True)
class FreiburgImport:
    """What `read_freiburg` read: the dataset and where its parts came from."""

    dataset: Dataset
    poses: Path
    pose_format: str
    labels: Path
    point_cloud_models: tuple[str, ...]


# --------------------------------------------------------------------------- numbers


def _numbers(text: str, count: int, where: str, what: str) -> np.ndarray:
    """``count`` finite numbers separated by commas (with spaces around) or by spaces alone."""
    stripped = text.strip()
    parts = [p.strip() for p in stripped.split(",")] if "," in stripped else stripped.split()
    if len(parts) != count:
        raise InputError(f"{where}: {what} must be {count} numbers, got {stripped!r}")
    try:
        if any(not p or len(p.split()) != 1 for p in parts):
            raise ValueError
        values = np.array([float(p) for p in parts])
    except ValueError:
        raise InputError(f"{where}: {what} must be numbers, got {stripped!r}") from None
    if not np.all(np.isfinite(values)):
        raise InputError(f"{where}: {what} must be finite, got {stripped!r}")
    return values


def _translation(text: str, where: str) -> np.ndarray:
    values = _numbers(text, 3, where, "translation")
    if np.abs(values).max() > MAX_TRANSLATION:
        raise InputError(
            f"{where}: translation {text.strip()!r} is beyond ±{MAX_TRANSLATION:g} m "
            "(the file's units must be metres)"
        )
    return values


def _quaternion(text: str, where: str, what: str) -> np.ndarray:
    values = _numbers(text, 4, where, what)
    try:
        return validate_quaternion(values, what)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


# --------------------------------------------------------------------------- pose files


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


def is_authors_line(line: str) -> bool:
    """Whether a line has the shape of the authors' pose file (``NAME: x, y, z; …``)."""
    return _AUTHORS_LINE.match(line) is not None


def _read_lines(path: Path) -> list[str]:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    if size > MAX_FILE_BYTES:
        raise InputError(f"{path}: larger than {MAX_FILE_BYTES // 1024**2} MiB")
    try:
        return path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None


def _first_line(path: Path) -> str:
    """The first non-blank line of a text file (at most 4 KiB read), or ''."""
    try:
        with path.open("rb") as handle:
            head = handle.read(4096).decode("utf-8-sig", errors="replace")
    except OSError:
        return ""
    return next((line for line in head.splitlines() if line.strip()), "")


def _authors_base(field: str, where: str) -> np.ndarray | None:
    if not field.strip():
        return None
    if len(field) < BASE_FIELD_MIN_CHARS:
        raise InputError(
            f"{where}: base rotation {field.strip()!r} is too short to be a quaternion "
            "w, x, y, z (the authors' code ignores a field of 5 characters or fewer; "
            "leave it empty for none)"
        )
    if len(field) > BASE_FIELD_MAX_CHARS:
        raise InputError(
            f"{where}: base rotation field is {len(field)} characters long; the authors' code "
            f"ignores fields of {BASE_FIELD_MAX_CHARS + 1} or more, so it is refused here "
            "(shorten the numbers, or leave it empty for none)"
        )
    return _quaternion(field, where, "base rotation")


def _authors_row(line: str, where: str, objects: set[str]) -> PoseRow:
    name, colon, rest = line.partition(":")
    if not colon:
        raise InputError(f"{where}: expected 'NAME: x, y, z; w, x, y, z ;[w, x, y, z ;]'")
    if ":" in rest:
        raise InputError(f"{where}: more than one ':' on the line")
    name = name.strip()
    match = _AUTHORS_NAME.fullmatch(name)
    if match is None:
        raise InputError(
            f"{where}: scene name {name!r} must be REFERENCE_OBJECT_INDEX "
            "(object names of letters and digits, the index a number)"
        )
    reference, obj, _ = match.groups()
    for part in (reference, obj):
        if part not in objects:
            raise InputError(f"{where}: object {part!r} has no model in {OBJECTS_DIR}/")
    fields = rest.split(";")
    if len(fields) < 2 or not fields[1].strip():
        raise InputError(
            f"{where}: expected translation and rotation separated by ';', got {rest.strip()!r}"
        )
    extra = [f for f in fields[3:] if f.strip()]
    if extra:
        raise InputError(
            f"{where}: unexpected text after the base rotation field: {extra[0].strip()!r}"
        )
    base = _authors_base(fields[2], where) if len(fields) > 2 else None
    return _pose_row(name, (reference, obj), fields[0], fields[1], base, where)


def _pose_row(
    name: str,
    objects: tuple[str, str],
    translation: str,
    rotation: str,
    base: np.ndarray | None,
    where: str,
) -> PoseRow:
    """A row from its checked parts and the text of its translation and rotation."""
    return PoseRow(
        name,
        *objects,
        _translation(translation, where),
        _quaternion(rotation, where, "rotation"),
        base,
        0,  # the caller knows the line number
    )


def _table_row(line: str, where: str, objects: set[str]) -> PoseRow:
    fields = line.split(";")
    if len(fields) != 4:
        raise InputError(
            f"{where}: expected 4 ';'-separated fields "
            f"(name;translation;rotation;base rotation), got {len(fields)}"
        )
    name = fields[0].strip()
    if not name:
        raise InputError(f"{where}: empty scene name")
    try:
        reference, obj = split_scene_name(name, objects)
    except ValueError as exc:
        raise InputError(f"{where}: {exc}") from None
    base = _quaternion(fields[3], where, "base rotation") if fields[3].strip() else None
    return _pose_row(name, (reference, obj), fields[1], fields[2], base, where)


def read_pose_file(path: str | Path, objects: set[str]) -> tuple[list[PoseRow], str]:
    """Every scene of a pose file and the file's format (`AUTHORS_FORMAT` or `TABLE_FORMAT`).

    The format is told by the first non-blank line: the authors' shape, or else the header of
    a ``scenes.txt`` table.  ``objects`` are the object names that have models.

    Raises
    ------
    InputError
        An unreadable file or a broken line (the message names file and line).
    """
    path = Path(path)
    lines = _read_lines(path)
    first = next((i for i, line in enumerate(lines) if line.strip()), None)
    if first is None:
        raise InputError(f"{path}: empty file (expected one scene a line)")
    if is_authors_line(lines[first]):
        pose_format, parse, start = AUTHORS_FORMAT, _authors_row, first
    else:
        pose_format, parse, start = TABLE_FORMAT, _table_row, first + 1  # skip the header
    rows: list[PoseRow] = []
    seen: dict[str, int] = {}
    for number, line in enumerate(lines[start:], start=start + 1):
        if not line.strip():
            continue
        where = f"{path}:{number}"
        row = parse(line, where, objects)
        if row.name in seen:
            raise InputError(
                f"{where}: scene {row.name!r} is listed twice (first on line {seen[row.name]})"
            )
        seen[row.name] = number
        rows.append(replace(row, line=number))
    if not rows:
        raise InputError(f"{path}: no scenes (only a header line)")
    return rows, pose_format


def find_pose_file(root: Path) -> Path:
    """``scenes.txt`` in ``root``, else the one ``*.txt`` there in the authors' format."""
    if (root / SCENES_FILE).is_file():
        return root / SCENES_FILE
    candidates = [p for p in sorted(root.glob("*.txt")) if is_authors_line(_first_line(p))]
    return _only_one(
        root,
        candidates,
        "pose file",
        f"neither {SCENES_FILE} nor a *.txt whose first line reads 'NAME: x, y, z; w, x, y, z ;'",
        "--poses",
    )


def _only_one(root: Path, candidates: list[Path], what: str, none: str, option: str) -> Path:
    """The single candidate file, or an `InputError` saying there are none or several."""
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        raise InputError(f"{root}: no {what}: {none} (name one with {option} FILE)")
    names = ", ".join(p.name for p in candidates)
    raise InputError(f"{root}: several {what}s ({names}); choose one with {option} FILE")


# --------------------------------------------------------------------------- labels


def read_label_file(path: str | Path) -> dict[str, tuple[str, int]]:
    """scene → (label, line) from ``scene<TAB>label`` lines, with or without a header line.

    Raises
    ------
    InputError
        A line without exactly two tab-separated fields, an empty field, a scene listed
        twice (the message names file and line).
    """
    path = Path(path)
    lines = _read_lines(path)
    head = lines[0].split("\t") if lines else []
    if len(head) >= 2 and head[0].strip().lower() == "scene":
        return {name: (label, n) for n, (name, label, _) in enumerate(read_labels(path), 2)}
    labels: dict[str, tuple[str, int]] = {}
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        cells = line.split("\t")
        if len(cells) != 2:
            raise InputError(
                f"{path}:{number}: expected NAME<TAB>label (2 tab-separated fields), "
                f"got {len(cells)}"
            )
        name, label = cells[0].strip(), cells[1].strip()
        if not name or not label:
            raise InputError(f"{path}:{number}: scene name and label must not be empty")
        if name in labels:
            raise InputError(f"{path}:{number}: scene {name!r} is listed twice")
        labels[name] = (label, number)
    if not labels:
        raise InputError(f"{path}: no labels")
    return labels


def find_label_file(root: Path, poses: Path, names: set[str]) -> Path:
    """``labels.tsv`` in ``root``, else the one ``*.tsv`` / ``*.txt`` whose first line is
    ``NAME<TAB>label`` with NAME a scene of the pose file."""
    if (root / LABELS_FILE).is_file():
        return root / LABELS_FILE
    candidates = []
    for path in sorted([*root.glob("*.tsv"), *root.glob("*.txt")]):
        if path.resolve() == poses.resolve():
            continue
        cells = _first_line(path).split("\t")
        if len(cells) == 2 and cells[0].strip() in names:
            candidates.append(path)
    return _only_one(
        root,
        candidates,
        "label file",
        f"neither {LABELS_FILE} nor a file of NAME<TAB>label lines naming the pose file's scenes",
        "--labels",
    )


# --------------------------------------------------------------------------- import


def _model_files(object_dir: Path) -> dict[str, Path]:
    found: dict[str, Path] = {}
    if not object_dir.is_dir():
        return found
    for suffix in MODEL_SUFFIXES:  # earlier suffixes win
        for path in sorted(object_dir.iterdir()):
            if path.suffix.lower() == suffix and path.is_file():
                found.setdefault(path.stem, path)
    return found


def _scene(row: PoseRow, models: dict[str, Path], root: Path, relation: str) -> Scene:
    """The row as a teachbot scene: the authors' frame lifted so the reference stands on z = 0."""
    base = Pose() if row.base_rotation is None else Pose(np.zeros(3), row.base_rotation)
    vertices = load_model(models[row.reference]).mesh.vertices
    lift = np.array([0.0, 0.0, -float(base.apply(vertices)[:, 2].min())])
    return Scene(
        name=row.name,
        reference=Placement(
            f"{OBJECTS_DIR}/{models[row.reference].name}", Pose(lift, base.rotation)
        ),
        object=Placement(
            f"{OBJECTS_DIR}/{models[row.object].name}", Pose(row.translation + lift, row.rotation)
        ),
        relation=relation,
        source=SOURCE,
        base_dir=root.resolve(),
    )


def read_freiburg(
    directory: str | Path, poses: str | Path | None = None, labels: str | Path | None = None
) -> FreiburgImport:
    """Read a Freiburg dataset folder (see the module docstring) and say what was read.

    Parameters
    ----------
    directory : path
        The dataset folder (``objects/`` and, unless given, the pose and label files).
    poses : path, optional
        The pose file, in either format; default `find_pose_file`.
    labels : path, optional
        The label file; default `find_label_file`.

    Raises
    ------
    InputError
        Missing files, malformed lines (file and line named), unreadable models, labels or
        splits naming unknown scenes.
    """
    root = Path(directory)
    if not root.is_dir():
        raise InputError(f"{root}: dataset folder not found")
    object_dir = root / OBJECTS_DIR
    models = _model_files(object_dir)
    if not models:
        suffixes = ", ".join(f"*{s}" for s in MODEL_SUFFIXES)
        raise InputError(f"{object_dir}: no object models ({suffixes}) found")
    poses_path = Path(poses) if poses is not None else find_pose_file(root)
    rows, pose_format = read_pose_file(poses_path, set(models))
    names = {row.name for row in rows}
    labels_path = Path(labels) if labels is not None else find_label_file(root, poses_path, names)
    label_of = read_label_file(labels_path)
    for name, (_, number) in label_of.items():
        if name not in names:
            raise InputError(f"{labels_path}:{number}: scene {name!r} is not in {poses_path.name}")
    for row in rows:
        if row.name not in label_of:
            raise InputError(
                f"{poses_path}:{row.line}: scene {row.name!r} has no label in {labels_path.name}"
            )
    used = sorted({row.reference for row in rows} | {row.object for row in rows})
    for stem in used:
        load_model(models[stem])  # raises ModelLoadError naming the file
    scenes = [_scene(row, models, root, label_of[row.name][0]) for row in rows]
    splits = read_splits(root / SPLITS_DIR, names)
    clouds = tuple(s for s in used if models[s].suffix.lower() == ".pcd")
    return FreiburgImport(
        Dataset(scenes, [False] * len(scenes), splits, root),
        poses_path,
        pose_format,
        labels_path,
        clouds,
    )


def import_freiburg(
    directory: str | Path, poses: str | Path | None = None, labels: str | Path | None = None
) -> Dataset:
    """Read a Freiburg dataset folder into a `Dataset` (see the module docstring).

    Returns
    -------
    Dataset
        One scene per labelled line, models referring to ``objects/NAME.EXT``; the splits
        when the folder has them.

    Raises
    ------
    InputError
        As `read_freiburg`.
    """
    return read_freiburg(directory, poses, labels).dataset
