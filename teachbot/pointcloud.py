"""Point-cloud object models: a small reader for PCD files and a mesh built from a cloud.

The Freiburg authors' object models are PCD point clouds (PCL's format).  `read_pcd` reads
the ``ascii``, ``binary`` and ``binary_compressed`` (LZF, field by field) encodings of PCD
v0.5–0.7 and returns the ``x y z`` columns; every header line is checked and
the sizes are bounded before anything is allocated.  Points whose coordinates are NaN are
PCL's "invalid point" marker and are dropped; infinite or out-of-range coordinates are
errors.  `hull_mesh` gives a cloud the triangle mesh that collision checks and placement need:
its convex hull (concave objects such as bowls become solid there; the descriptor uses the
cloud's own points).

Files are only parsed, never executed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teachbot.errors import ModelLoadError
from teachbot.lazy_module import LazyModule

trimesh = LazyModule("trimesh")

PCD_SUFFIX = ".pcd"
MAX_PCD_BYTES = 512 * 1024**2
MAX_POINTS = 5_000_000
MAX_HEADER_BYTES = 64 * 1024
MAX_FIELDS = 64
MAX_FIELD_COUNT = 4096
# A household object model is well under a metre; a coordinate beyond this is a unit error.
MAX_COORDINATE = 1_000.0
_TYPES = {("F", 4): "f4", ("F", 8): "f8"}
_TYPES.update({("I", n): f"i{n}" for n in (1, 2, 4, 8)})
_TYPES.update({("U", n): f"u{n}" for n in (1, 2, 4, 8)})
_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS")


def _integer(value: str, path: Path, key: str, low: int, high: int) -> int:
    try:
        number = int(value)
    except ValueError:
        raise ModelLoadError(
            f"{path}: PCD header {key} must be an integer, got {value!r}"
        ) from None
    if not low <= number <= high:
        raise ModelLoadError(f"{path}: PCD header {key} must be in [{low}, {high}], got {number}")
    return number


def _header(data: bytes, path: Path) -> tuple[dict[str, list[str]], str, int]:
    """Header entries, the DATA encoding, and the offset where the data starts."""
    entries: dict[str, list[str]] = {}
    offset = 0
    while True:
        end = data.find(b"\n", offset)
        if end < 0 or end > MAX_HEADER_BYTES:
            raise ModelLoadError(f"{path}: not a PCD file (no DATA line in its header)")
        try:
            line = data[offset:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise ModelLoadError(f"{path}: not a PCD file (the header is not text)") from None
        offset = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        key = key.upper()
        if key == "DATA":
            if len(values) != 1:
                raise ModelLoadError(f"{path}: PCD header DATA must name one encoding")
            return entries, values[0].lower(), offset
        if key not in _KEYS:
            raise ModelLoadError(f"{path}: unknown PCD header line {line[:60]!r}")
        if key in entries:
            raise ModelLoadError(f"{path}: PCD header {key} appears twice")
        if len(values) > MAX_FIELDS and key in ("FIELDS", "SIZE", "TYPE", "COUNT"):
            raise ModelLoadError(f"{path}: PCD header {key} lists more than {MAX_FIELDS} fields")
        entries[key] = values


def _layout(entries: dict[str, list[str]], path: Path) -> tuple[np.dtype, int]:
    """The record dtype of one point and the number of points."""
    for key in ("FIELDS", "SIZE", "TYPE", "WIDTH", "HEIGHT"):
        if key not in entries or not entries[key]:
            raise ModelLoadError(f"{path}: PCD header has no {key} line")
    fields = entries["FIELDS"]
    sizes = entries["SIZE"]
    types = entries["TYPE"]
    counts = entries.get("COUNT", ["1"] * len(fields))
    if not len(fields) == len(sizes) == len(types) == len(counts):
        raise ModelLoadError(
            f"{path}: PCD header FIELDS, SIZE, TYPE and COUNT must have as many entries "
            f"({len(fields)}, {len(sizes)}, {len(types)}, {len(counts)})"
        )
    if len(set(fields)) != len(fields):
        raise ModelLoadError(f"{path}: PCD header FIELDS names a field twice")
    missing = [axis for axis in "xyz" if axis not in fields]
    if missing:
        raise ModelLoadError(f"{path}: the PCD cloud has no {', '.join(missing)} field")
    columns = []
    for name, size, kind, count in zip(fields, sizes, types, counts, strict=True):
        width = _integer(size, path, "SIZE", 1, 8)
        code = _TYPES.get((kind.upper(), width))
        if code is None:
            raise ModelLoadError(
                f"{path}: PCD field {name!r} has unsupported TYPE {kind} SIZE {size}"
            )
        repeat = _integer(count, path, "COUNT", 1, MAX_FIELD_COUNT)
        if name in "xyz" and (repeat != 1 or code[0] != "f"):
            raise ModelLoadError(f"{path}: PCD field {name!r} must be one float (F 4 or F 8)")
        # '_' is PCL's padding field and may repeat; give every column a unique name.
        columns.append((f"{len(columns)}:{name}", "<" + code, (repeat,) if repeat > 1 else ()))
    dtype = np.dtype([(n, c, s) if s else (n, c) for n, c, s in columns])
    width = _integer(entries["WIDTH"][0], path, "WIDTH", 1, MAX_POINTS)
    height = _integer(entries["HEIGHT"][0], path, "HEIGHT", 1, MAX_POINTS)
    if width * height > MAX_POINTS:
        raise ModelLoadError(f"{path}: the PCD cloud has more than {MAX_POINTS:,} points")
    points = width * height
    if "POINTS" in entries:
        declared = _integer(entries["POINTS"][0], path, "POINTS", 0, MAX_POINTS)
        if declared != points:
            raise ModelLoadError(
                f"{path}: PCD header POINTS {declared} differs from WIDTH × HEIGHT = {points}"
            )
    return dtype, points


def _ascii_records(text: bytes, dtype: np.dtype, points: int, path: Path) -> np.ndarray:
    values_per_point = sum(int(np.prod(dtype[n].shape or (1,))) for n in dtype.names)
    rows = [line for line in text.split(b"\n") if line.strip()]
    if len(rows) != points:
        raise ModelLoadError(
            f"{path}: the PCD header declares {points} points, the data holds {len(rows)}"
        )
    try:
        flat = np.array(b" ".join(rows).split(), dtype=float)
    except ValueError:
        raise ModelLoadError(f"{path}: the PCD data holds something that is not a number") from None
    if flat.size != points * values_per_point:
        raise ModelLoadError(
            f"{path}: every PCD point must have {values_per_point} values "
            f"(got {flat.size} values for {points} points)"
        )
    return flat.reshape(points, values_per_point)


def _name(dtype: np.dtype, axis: str) -> str:
    return next(n for n in dtype.names if n.split(":", 1)[1] == axis)


def _column(dtype: np.dtype, axis: str) -> int:
    """Index of a field's first value in a flat row of all values."""
    index = 0
    for name in dtype.names:
        if name.split(":", 1)[1] == axis:
            return index
        index += int(np.prod(dtype[name].shape or (1,)))
    raise AssertionError(axis)  # _layout checked x, y, z exist


def read_pcd(path: str | Path) -> np.ndarray:
    """The ``x y z`` points of a PCD file (``DATA ascii``, ``binary``, ``binary_compressed``).

    Returns
    -------
    (n, 3) float64 array: the valid points (NaN points dropped).

    Raises
    ------
    ModelLoadError
        Missing, oversized, malformed or truncated file, unsupported encoding or field type,
        non-finite or out-of-range coordinates, or no valid point; the message names the file.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError:
        raise ModelLoadError(f"{path}: point-cloud file not found") from None
    if size > MAX_PCD_BYTES:
        raise ModelLoadError(f"{path}: the PCD file is larger than {MAX_PCD_BYTES // 1024**2} MiB")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelLoadError(f"{path}: cannot read ({exc})") from None
    entries, encoding, offset = _header(data, path)
    dtype, points = _layout(entries, path)
    if encoding == "ascii":
        rows = _ascii_records(data[offset:], dtype, points, path)
        xyz = rows[:, [_column(dtype, axis) for axis in "xyz"]]
        if all(dtype[_name(dtype, axis)] == np.dtype("<f4") for axis in "xyz"):
            with np.errstate(over="ignore"):  # out-of-range values are refused below
                xyz = xyz.astype(np.float32).astype(float)  # F 4 fields hold float32, as in PCL
    elif encoding == "binary":
        needed = points * dtype.itemsize
        if len(data) - offset < needed:
            raise ModelLoadError(
                f"{path}: the PCD data is truncated ({len(data) - offset} bytes, "
                f"{points} points of {dtype.itemsize} bytes need {needed})"
            )
        records = np.frombuffer(data, dtype=dtype, count=points, offset=offset)
        xyz = np.column_stack([records[_name(dtype, axis)].astype(float) for axis in "xyz"])
    elif encoding == "binary_compressed":
        xyz = _compressed_xyz(data[offset:], dtype, points, path)
    else:
        raise ModelLoadError(f"{path}: unknown PCD DATA encoding {encoding!r}")
    xyz = xyz[~np.isnan(xyz).any(axis=1)]  # NaN marks PCL's invalid points
    if not np.all(np.isfinite(xyz)):
        raise ModelLoadError(f"{path}: the PCD cloud has infinite coordinates")
    if xyz.size and np.abs(xyz).max() > MAX_COORDINATE:
        raise ModelLoadError(
            f"{path}: a PCD coordinate is beyond ±{MAX_COORDINATE:g} m (are the units metres?)"
        )
    if len(xyz) < 4:
        raise ModelLoadError(f"{path}: the PCD cloud has fewer than 4 valid points")
    return np.ascontiguousarray(xyz, dtype=float)


def _compressed_xyz(data: bytes, dtype: np.dtype, points: int, path: Path) -> np.ndarray:
    """x, y, z of ``binary_compressed`` data: two uint32 sizes, then LZF of the fields laid out
    one after another (all points' first field, then all points' second, ...)."""
    if len(data) < 8:
        raise ModelLoadError(f"{path}: the PCD compressed data is truncated")
    packed, unpacked = (int(v) for v in np.frombuffer(data, dtype="<u4", count=2))
    if unpacked != points * dtype.itemsize:
        raise ModelLoadError(
            f"{path}: the PCD compressed data unpacks to {unpacked} bytes, "
            f"{points} points of {dtype.itemsize} bytes need {points * dtype.itemsize}"
        )
    if packed > len(data) - 8:
        raise ModelLoadError(f"{path}: the PCD compressed data is truncated")
    raw = lzf_decompress(data[8 : 8 + packed], unpacked, path)
    columns, start = {}, 0
    for name in dtype.names:
        field = dtype[name]
        width = field.itemsize * points
        columns[name.split(":", 1)[1]] = (start, field)
        start += width
    xyz = []
    for axis in "xyz":
        begin, field = columns[axis]
        xyz.append(np.frombuffer(raw, dtype=field, count=points, offset=begin).astype(float))
    return np.column_stack(xyz)


def lzf_decompress(data: bytes, size: int, path: Path | str = "<data>") -> bytes:
    """Undo LZF compression (liblzf's format, as PCL writes it) into exactly ``size`` bytes.

    Raises
    ------
    ModelLoadError
        The stream is malformed: a reference before the start, a run past ``size`` or past the
        input's end, or the output is not ``size`` bytes long.
    """
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        control = data[i]
        i += 1
        if control < 32:  # a literal run of control + 1 bytes
            length = control + 1
            if i + length > n or len(out) + length > size:
                raise ModelLoadError(f"{path}: the PCD compressed data is corrupt (literal run)")
            out += data[i : i + length]
            i += length
            continue
        length = control >> 5
        if length == 7:
            if i >= n:
                raise ModelLoadError(f"{path}: the PCD compressed data is corrupt (length)")
            length += data[i]
            i += 1
        if i >= n:
            raise ModelLoadError(f"{path}: the PCD compressed data is corrupt (offset)")
        back = ((control & 0x1F) << 8) + data[i] + 1
        i += 1
        length += 2
        start = len(out) - back
        if start < 0 or len(out) + length > size:
            raise ModelLoadError(f"{path}: the PCD compressed data is corrupt (back reference)")
        if back >= length:
            out += out[start : start + length]
        else:  # the copy overlaps what it writes: repeat the last `back` bytes
            pattern = bytes(out[start:])
            out += (pattern * (length // back + 1))[:length]
    if len(out) != size:
        raise ModelLoadError(
            f"{path}: the PCD compressed data unpacks to {len(out)} bytes, not {size}"
        )
    return bytes(out)


def hull_mesh(points: np.ndarray, name: str = "point cloud") -> trimesh.Trimesh:
    """The convex hull of a point cloud as a closed triangle mesh.

    Raises
    ------
    ModelLoadError
        The points are flat or collinear, so they enclose no volume.
    """
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=float)
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError) as exc:
        raise ModelLoadError(
            f"{name}: the points enclose no volume (flat or collinear), so no mesh can be "
            f"built from them ({str(exc).splitlines()[0]})"
        ) from None
    mesh = trimesh.Trimesh(points[hull.vertices], _reindex(hull), process=True)
    mesh.fix_normals()
    return mesh


def _reindex(hull) -> np.ndarray:
    lookup = np.full(len(hull.points), -1, dtype=np.int64)
    lookup[hull.vertices] = np.arange(len(hull.vertices))
    return lookup[hull.simplices]
