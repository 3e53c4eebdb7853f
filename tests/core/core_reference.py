"""The reference outputs of the authors' C++ code, read for the core tests.

The reference folder (``shared/reference``, beside the repository clone) is found from
this file's location, or from ``$TEACHBOT_REFERENCE_DIR``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LEAVES = ("leaf0.03", "leaf0.01")
POSES = (
    "pose0_on_top",
    "pose1_beside_x",
    "pose2_lying_beside_y",
    "pose3_tilted_above",
    "pose4_far_corner",
)


def reference_dir() -> Path:
    """The folder of the C++ reference outputs (README.md, leaf0.03/, leaf0.01/)."""
    env = os.environ.get("TEACHBOT_REFERENCE_DIR")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[3] / "shared" / "reference")
    for candidate in candidates:
        if (candidate / "leaf0.03" / "descriptors.txt").is_file():
            return candidate
    raise FileNotFoundError(
        "reference outputs not found (looked in "
        + ", ".join(str(c) for c in candidates)
        + "); set TEACHBOT_REFERENCE_DIR"
    )


def load_cloud(path: Path) -> np.ndarray:
    """An ``.xyz`` fixture cloud: exact float32 values."""
    return np.loadtxt(path, dtype=np.float32)


@dataclass(frozen=True)
class ReferenceLeaf:
    """One leaf size of the reference: the clouds, the poses and the C++ descriptors."""

    leaf: str
    box: np.ndarray  # (N, 3) the fixed reference object
    cylinder: np.ndarray  # (M, 3) the object, untransformed
    moved: dict[str, np.ndarray]  # pose name -> the cylinder exactly as the C++ code saw it
    matrices: dict[str, np.ndarray]  # pose name -> float32 4x4 matrix
    descriptors: dict[str, np.ndarray]  # pose name -> (39,) output of the C++ code


def _read_matrices(path: Path) -> dict[str, np.ndarray]:
    matrices, name = {}, None
    for line in path.read_text().splitlines():
        if line.startswith("pose"):
            name = line.split()[0]
        elif "matrix" in line and name is not None:
            values = np.array(line.split("=")[1].split(), dtype=np.float32)
            matrices[name] = values.reshape(4, 4)
    return matrices


def _read_descriptors(path: Path) -> dict[str, np.ndarray]:
    out = {}
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, *values = line.split()
            out[name] = np.array(values, dtype=np.float64)
    return out


_CACHE: dict[str, ReferenceLeaf] = {}


def reference_leaf(leaf: str) -> ReferenceLeaf:
    if leaf not in _CACHE:
        folder = reference_dir() / leaf
        _CACHE[leaf] = ReferenceLeaf(
            leaf=leaf,
            box=load_cloud(folder / "box_downsampled.xyz"),
            cylinder=load_cloud(folder / "cylinder_downsampled.xyz"),
            moved={p: load_cloud(folder / f"cylinder_{p}.xyz") for p in POSES},
            matrices=_read_matrices(folder / "poses_and_matrices.txt"),
            descriptors=_read_descriptors(folder / "descriptors.txt"),
        )
    return _CACHE[leaf]
