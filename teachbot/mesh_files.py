"""Checks on a mesh file before trimesh parses it: size, triangle count, truncation.

trimesh reads a file whole into memory before it can fail, so an 8 GB file (or one that
claims a billion triangles) must be refused first.  `check_mesh_file` looks at the file's
size and, for the formats that state or allow counting their faces cheaply (STL, OBJ, PLY,
OFF), streams the count without building anything.  A binary STL shorter than its header
promises is reported as truncated.
"""

from __future__ import annotations

import re
from pathlib import Path

from teachbot.errors import ModelLoadError

CHUNK = 1 << 20
STL_HEADER = 84
STL_TRIANGLE = 50
MAX_TEXT_HEADER = 64 * 1024
_PLY_FACES = re.compile(rb"^element\s+face\s+(\d+)\s*$", re.MULTILINE)
_PLY_VERTICES = re.compile(rb"^element\s+vertex\s+(\d+)\s*$", re.MULTILINE)


def _too_many(path: Path, faces: int, max_faces: int) -> ModelLoadError:
    return ModelLoadError(
        f"{path}: {faces} triangles (at most {max_faces}; TEACHBOT_MAX_MESH_FACES raises the limit)"
    )


def _check_stl(path: Path, size: int, max_faces: int) -> None:
    with open(path, "rb") as handle:
        head = handle.read(STL_HEADER)
    if len(head) == STL_HEADER:
        count = int.from_bytes(head[80:84], "little")
        if size == STL_HEADER + STL_TRIANGLE * count:  # a complete binary STL
            if count > max_faces:
                raise _too_many(path, count, max_faces)
            return
    if head.lstrip()[:5].lower() == b"solid":
        _count_lines(path, (b"facet",), max_faces)
        return
    if len(head) < STL_HEADER:
        raise ModelLoadError(
            f"{path}: truncated STL file ({size} bytes; a binary STL has at least {STL_HEADER})"
        )
    expected = STL_HEADER + STL_TRIANGLE * count
    if size < expected:
        raise ModelLoadError(
            f"{path}: truncated binary STL: its header promises {count} triangles "
            f"({expected} bytes), the file has {size} bytes"
        )
    if count > max_faces:
        raise _too_many(path, count, max_faces)


def _count_lines(path: Path, starts: tuple[bytes, ...], max_faces: int) -> int:
    """Lines that start (after blanks) with one of ``starts``, read in chunks."""
    count = 0
    tail = b""
    with open(path, "rb") as handle:
        while chunk := handle.read(CHUNK):
            block = tail + chunk
            lines = block.split(b"\n")
            tail = lines.pop()
            count += sum(1 for line in lines if line.lstrip().startswith(starts))
            if count > max_faces:
                raise _too_many(path, count, max_faces)
    if tail.lstrip().startswith(starts):
        count += 1
    if count > max_faces:
        raise _too_many(path, count, max_faces)
    return count


def _check_ply(path: Path, max_faces: int) -> None:
    with open(path, "rb") as handle:
        head = handle.read(MAX_TEXT_HEADER)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise ModelLoadError(f"{path}: not a PLY file (no 'ply' … 'end_header' header)")
    header = head[:end]
    for pattern in (_PLY_FACES, _PLY_VERTICES):
        match = pattern.search(header)
        if match and int(match[1]) > 3 * max_faces:
            raise _too_many(path, int(match[1]), max_faces)
    faces = _PLY_FACES.search(header)
    if faces and int(faces[1]) > max_faces:
        raise _too_many(path, int(faces[1]), max_faces)


def _check_off(path: Path, max_faces: int) -> None:
    with open(path, "rb") as handle:
        head = handle.read(MAX_TEXT_HEADER)
    numbers = [
        line.split()
        for line in head.splitlines()
        if line.strip() and not line.lstrip().startswith(b"#")
    ]
    if not numbers or not numbers[0][0].upper().endswith(b"OFF"):
        raise ModelLoadError(f"{path}: not an OFF file")
    counts = numbers[0][1:] if len(numbers[0]) > 1 else (numbers[1] if len(numbers) > 1 else [])
    if len(counts) >= 2 and counts[1].isdigit() and int(counts[1]) > max_faces:
        raise _too_many(path, int(counts[1]), max_faces)


def check_mesh_file(path: Path, max_bytes: int, max_faces: int) -> None:
    """Refuse a mesh file that is too large, has too many faces, or is a truncated STL.

    Parameters
    ----------
    path : Path
        An existing file with one of the mesh suffixes.
    max_bytes, max_faces : int
        The limits (`teachbot.geometry.MAX_MESH_BYTES` / ``MAX_MESH_FACES`` unless the
        environment raises them).

    Raises
    ------
    ModelLoadError
        Naming the file, the size or count found, the limit and how to raise it.
    """
    size = path.stat().st_size
    if size > max_bytes:
        raise ModelLoadError(
            f"{path}: mesh file of {size / 1e6:.1f} MB (at most {max_bytes / 1e6:.1f} MB; "
            "TEACHBOT_MAX_MESH_BYTES raises the limit)"
        )
    suffix = path.suffix.lower()
    try:
        if suffix == ".stl":
            _check_stl(path, size, max_faces)
        elif suffix == ".obj":
            _count_lines(path, (b"f ", b"f\t"), max_faces)
        elif suffix == ".ply":
            _check_ply(path, max_faces)
        elif suffix == ".off":
            _check_off(path, max_faces)
    except OSError as exc:
        raise ModelLoadError(f"{path}: cannot read mesh ({exc.strerror or exc})") from None
