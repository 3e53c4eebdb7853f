"""A dataset of labelled scenes and its on-disk layout (the Freiburg dataset's, in teachbot form).

Layout of a dataset folder::

    scenes/NAME.json                    one teachbot-scene/1 file per scene
    labels.tsv                          header, then  scene<TAB>relation[<TAB>held_out]
    cross_validation_splits/split{i}_train.txt, split{i}_test.txt   (i = 1 … 15)
    objects/                            mesh files the scenes refer to (imported datasets)

``held_out`` is ``1`` for scenes of relations kept out of training (paper §7.E), else ``0``;
a ``labels.tsv`` without that column (the Freiburg one: ``scene<TAB>label``) holds base scenes
only.  Split files list scene names, one a line.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import threading
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET, Preset, get_preset
from teachbot.errors import InputError
from teachbot.geometry import BUILTIN_PREFIX, DEFAULT_LEAF
from teachbot.scene import Placement, Scene, load_scene, save_scene

SPLITS = 15
TRAIN_FRACTION = 0.75
LABELS_FILE = "labels.tsv"
SCENES_DIR = "scenes"
SPLITS_DIR = "cross_validation_splits"
OBJECTS_DIR = "objects"

Split = tuple[list[str], list[str]]


def make_splits(
    names: list[str], seed: int = 0, count: int = SPLITS, train_fraction: float = TRAIN_FRACTION
) -> list[Split]:
    """``count`` seeded random (train, test) splits of ``names`` (``train_fraction`` to train)."""
    rng = np.random.default_rng([seed, 7_515])
    train_size = round(train_fraction * len(names))
    splits = []
    for _ in range(count):
        order = rng.permutation(len(names))
        splits.append(
            ([names[i] for i in order[:train_size]], [names[i] for i in order[train_size:]])
        )
    return splits


class Dataset:
    """Labelled scenes with held-out flags and cross-validation splits.

    Parameters
    ----------
    scenes : list of Scene
        Each with its ``relation`` set.
    held_out : list of bool
        Per scene: whether its relation is one kept out of training.
    splits : list of (train names, test names)
    root : Path or None
        The folder it was loaded from or written to.
    """

    def __init__(
        self,
        scenes: list[Scene],
        held_out: list[bool],
        splits: list[Split],
        root: Path | None = None,
    ) -> None:
        if len(scenes) != len(held_out):
            raise ValueError("scenes and held_out must have the same length")
        self.scenes = list(scenes)
        self.held_out = [bool(h) for h in held_out]
        self.splits = [(list(train), list(test)) for train, test in splits]
        self.root = None if root is None else Path(root)
        self._index = {scene.name: i for i, scene in enumerate(self.scenes)}
        if len(self._index) != len(self.scenes):
            duplicates = [n for n, c in Counter(s.name for s in self.scenes).items() if c > 1]
            raise ValueError(f"duplicate scene names: {', '.join(duplicates[:5])}")
        self._descriptors: dict[str, np.ndarray] = {}
        self._lock = threading.Lock()
        self._parent: tuple[Dataset, list[int]] | None = None

    # ------------------------------------------------------------------ access

    def __len__(self) -> int:
        return len(self.scenes)

    def __iter__(self) -> Iterator[Scene]:
        return iter(self.scenes)

    def __getitem__(self, key: int | str) -> Scene:
        return self.scenes[self._index[key]] if isinstance(key, str) else self.scenes[key]

    def __repr__(self) -> str:
        return (
            f"Dataset({len(self)} scenes, {sum(self.held_out)} held out, {len(self.splits)} splits)"
        )

    @property
    def names(self) -> list[str]:
        return [scene.name for scene in self.scenes]

    @property
    def relations(self) -> list[str | None]:
        """Each scene's relation, in order."""
        return [scene.relation for scene in self.scenes]

    def index(self, name: str) -> int:
        """Position of the scene called ``name``."""
        if name not in self._index:
            raise KeyError(name)
        return self._index[name]

    def counts(self, held_out: bool | None = None) -> dict[str, int]:
        """Scenes per relation (all, or only base / held-out ones)."""
        relations = [
            s.relation
            for s, h in zip(self.scenes, self.held_out, strict=True)
            if held_out is None or h == held_out
        ]
        return dict(Counter(relations))

    def _view(self, keep: list[int], splits: list[Split]) -> Dataset:
        view = Dataset(
            [self.scenes[i] for i in keep], [self.held_out[i] for i in keep], splits, self.root
        )
        view._parent = (self, keep)
        return view

    def base(self) -> Dataset:
        """The scenes of the base relations, with the splits."""
        return self._view([i for i, h in enumerate(self.held_out) if not h], self.splits)

    def held_out_scenes(self) -> Dataset:
        """The scenes of the held-out relations (no splits)."""
        return self._view([i for i, h in enumerate(self.held_out) if h], [])

    def subset(self, names: list[str]) -> Dataset:
        """The named scenes, in the given order (no splits)."""
        return self._view([self.index(n) for n in names], [])

    # ------------------------------------------------------------------ derived data

    def descriptors(
        self, preset: str | Preset = DEFAULT_PRESET, leaf: float = DEFAULT_LEAF
    ) -> np.ndarray:
        """Descriptor of every scene, shape (N, K); computed once per preset and leaf size."""
        resolved = get_preset(preset)
        key = json.dumps([resolved.to_json(), round(float(leaf), 9)], sort_keys=True)
        with self._lock:
            cached = self._descriptors.get(key)
        if cached is not None:
            return cached
        if self._parent is not None:
            parent, keep = self._parent
            values = parent.descriptors(resolved, leaf)[keep]
        elif self.scenes:
            values = np.stack([scene.descriptor(resolved, leaf) for scene in self.scenes])
        else:
            values = np.zeros((0, resolved.size))
        values.setflags(write=False)
        with self._lock:
            self._descriptors[key] = values
        return values

    def similarity(self) -> np.ndarray:
        """N × N labels: 1 where two scenes show the same relation, 0 otherwise (NaN unknown)."""
        relations = np.array([r if r is not None else "" for r in self.relations], dtype=object)
        same = (relations[:, None] == relations[None, :]).astype(float)
        unknown = relations == ""
        same[unknown, :] = np.nan
        same[:, unknown] = np.nan
        return same


# --------------------------------------------------------------------------- writing


def _replace_dir(staging: Path, target: Path) -> None:
    """Move a finished ``staging`` folder to ``target``, replacing an old dataset there."""
    if target.exists():
        if not target.is_dir():
            raise InputError(f"{target}: exists and is not a folder")
        contents = list(target.iterdir())
        if contents and not (target / LABELS_FILE).is_file():
            raise InputError(
                f"{target}: folder is not empty and holds no dataset ({LABELS_FILE}); "
                "not replacing it"
            )
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.replace(target, old / target.name)
        os.replace(staging, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staging, target)


def _copy_meshes(scene: Scene, objects: Path, copied: dict[Path, str]) -> Scene:
    """The scene with its mesh files copied to ``objects/`` and referred to from ``scenes/``."""
    placements = []
    for placement in (scene.reference, scene.object):
        if placement.model.startswith(BUILTIN_PREFIX):
            placements.append(placement)
            continue
        source = Path(placement.model)
        if not source.is_absolute() and scene.base_dir is not None:
            source = scene.base_dir / source
        source = source.resolve()
        if source not in copied:
            name, stem, n = source.name, source.stem, 1
            while name in copied.values():
                n += 1
                name = f"{stem}_{n}{source.suffix}"
            objects.mkdir(exist_ok=True)
            shutil.copyfile(source, objects / name)
            copied[source] = name
        placements.append(Placement(f"../{OBJECTS_DIR}/{copied[source]}", placement.pose))
    return Scene(scene.name, placements[0], placements[1], scene.relation, scene.source)


def write_dataset(dataset: Dataset, directory: str | Path) -> Path:
    """Write a dataset in the folder layout; all or nothing (built aside, then moved in place).

    Returns
    -------
    Path
        The folder written.
    """
    target = Path(directory)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    try:
        scenes_dir = staging / SCENES_DIR
        scenes_dir.mkdir()
        copied: dict[Path, str] = {}
        for scene in dataset.scenes:
            save_scene(
                _copy_meshes(scene, staging / OBJECTS_DIR, copied),
                scenes_dir / f"{scene.name}.json",
            )
        rows = ["scene\trelation\theld_out"]
        rows += [
            f"{s.name}\t{s.relation or ''}\t{int(h)}"
            for s, h in zip(dataset.scenes, dataset.held_out, strict=True)
        ]
        (staging / LABELS_FILE).write_text("\n".join(rows) + "\n", encoding="utf-8")
        splits_dir = staging / SPLITS_DIR
        splits_dir.mkdir()
        for i, (train, test) in enumerate(dataset.splits, start=1):
            (splits_dir / f"split{i}_train.txt").write_text(
                "".join(f"{n}\n" for n in train), encoding="utf-8"
            )
            (splits_dir / f"split{i}_test.txt").write_text(
                "".join(f"{n}\n" for n in test), encoding="utf-8"
            )
        _replace_dir(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    dataset.root = target
    return target


# --------------------------------------------------------------------------- reading


def read_labels(path: Path) -> list[tuple[str, str, bool]]:
    """Rows (scene, relation, held_out) of a labels.tsv; errors name file and line."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    if not lines:
        raise InputError(f"{path}: empty file (expected a header line 'scene<TAB>relation')")
    header = [h.strip().lower() for h in lines[0].split("\t")]
    if len(header) < 2 or header[0] != "scene" or header[1] not in ("relation", "label"):
        raise InputError(
            f"{path}:1: header must start with 'scene<TAB>relation' (or 'scene<TAB>label'), "
            f"got {lines[0]!r}"
        )
    has_flag = len(header) >= 3 and header[2] == "held_out"
    rows, seen = [], set()
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split("\t")
        if len(cells) != len(header):
            raise InputError(
                f"{path}:{number}: expected {len(header)} tab-separated fields, got {len(cells)}"
            )
        name, relation = cells[0].strip(), cells[1].strip()
        if not name or not relation:
            raise InputError(f"{path}:{number}: scene name and relation must not be empty")
        if name in seen:
            raise InputError(f"{path}:{number}: scene {name!r} is listed twice")
        seen.add(name)
        flag = False
        if has_flag:
            value = cells[2].strip()
            if value not in ("0", "1"):
                raise InputError(f"{path}:{number}: held_out must be 0 or 1, got {value!r}")
            flag = value == "1"
        rows.append((name, relation, flag))
    return rows


def read_splits(directory: Path, known: set[str]) -> list[Split]:
    """The split files of a dataset folder (none when the folder is missing)."""
    if not directory.is_dir():
        return []
    splits = []
    i = 1
    while (directory / f"split{i}_train.txt").is_file():
        parts = []
        for part in ("train", "test"):
            path = directory / f"split{i}_{part}.txt"
            if not path.is_file():
                raise InputError(f"{path}: file not found (split {i} has a training list)")
            names = []
            for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
                name = line.strip()
                if not name:
                    continue
                if name not in known:
                    raise InputError(f"{path}:{number}: unknown scene {name!r} (not in labels.tsv)")
                names.append(name)
            parts.append(names)
        splits.append((parts[0], parts[1]))
        i += 1
    return splits


def load_layout(directory: str | Path) -> Dataset:
    """Read a dataset folder in the layout of the module docstring.

    `teachbot.datasets.load_dataset` reads a Freiburg dataset folder as distributed too.

    Raises
    ------
    InputError
        A missing or malformed file; the message names the file (and line).
    """
    root = Path(directory)
    if not root.is_dir():
        raise InputError(f"{root}: dataset folder not found")
    rows = read_labels(root / LABELS_FILE)
    scenes = []
    for name, relation, _ in rows:
        path = root / SCENES_DIR / f"{name}.json"
        if not path.is_file():
            raise InputError(f"{path}: scene file not found (listed in {root / LABELS_FILE})")
        scene = load_scene(path, mesh_root=root)  # scenes name ../objects/NAME
        scene.relation = relation
        scenes.append(scene)
    splits = read_splits(root / SPLITS_DIR, {name for name, _, _ in rows})
    return Dataset(scenes, [flag for _, _, flag in rows], splits, root)
