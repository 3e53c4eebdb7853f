"""Saved metrics: an npz archive of numeric arrays plus a JSON header, never pickle.

A saved metric may come from someone else, so loading only parses: ``np.load`` with
``allow_pickle=False`` (object arrays are refused), a fixed set of array names per kind,
numeric dtypes, a size limit, and a header whose every field is type-checked.  Anything
else raises `InputError`.

A crafted file is bounded everywhere before it costs anything: the header's size, nesting
and integer digits, each array's size (read from its ``.npy`` header before the data), the
number of features and trees, the hyperparameters (`PARAMETER_RANGES`) and the magnitude of
the learned map (|L| ≤ `MAX_MAP_ENTRY`, not all zero).

Header (``header`` entry, UTF-8 JSON as uint8)::

    {"format": "teachbot-metric", "version": 1, "kind": "lmnn",
     "params": {...constructor parameters...}, "block_sizes": [18, 18, 3]}
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.errors import InputError
from teachbot.metrics.base import FEATURES, Metric
from teachbot.metrics.saving import FORMAT, VERSION, metric_to_bytes, save_metric

# Uncompressed bytes a metric file may expand to (a GB-LMNN with thousands of trees is
# a few MB; this only stops archives built to exhaust memory).
MAX_UNCOMPRESSED = 256 * 1024 * 1024
MAX_HEADER_BYTES = 64 * 1024
MAX_INT_DIGITS = 19  # a 64-bit integer; JSON may not hold more (Python would parse 4,300)
MAX_FEATURES = 4096  # sum of the block sizes (the descriptors have 39 or 27)
MAX_BLOCKS = 64
# Map entries beyond this are no learned metric (fitted maps stay within ~100) and would
# overflow squared distances; an all-zero map makes every distance 0.
MAX_MAP_ENTRY = 1e6
# name -> (type, lowest, highest) of every hyperparameter a saved file may set.  ``None``
# as the type marks parameters that hold objects at fit time and are never saved.
PARAMETER_RANGES: dict[str, tuple[type | None, float, float]] = {
    "k": (int, 1, 1000),
    "margin": (float, 1e-12, 1e6),
    "push_weight": (float, 0.0, 1e6),
    "max_iter": (int, 0, 100_000),
    "max_outer": (int, 0, 1000),
    "slack": (float, 0.0, 1e6),
    "prior_strength": (float, 0.0, 1e6),
    "n_estimators": (int, 0, 5000),
    "learning_rate": (float, 1e-12, 100.0),
    "max_depth": (int, 1, 64),
    "min_samples_leaf": (int, 1, 10_000_000),
    "lmnn_max_iter": (int, 0, 100_000),
    "refresh": (int, 1, 100_000),
    "impostors": (int, 1, 10_000),
    "batch": (int, 1, 100_000_000),  # None: every example an anchor
    "batch_rounds": (int, 1, 10_000),
    "random_state": (int, 0, 2**32 - 1),
    "init": (None, 0, 0),
    "linear": (None, 0, 0),
}
#: Kinds with a ``features`` parameter; a file written before it existed maps the raw
#: descriptor and loads so (never with `make_metric`'s tuned choice).
_FEATURE_KINDS = ("lmnn", "gb-lmnn")
_ARRAY_KEYS = {
    "baseline": set(),
    "lmnn": {"L"},
    "chi2-lmnn": {"L", "margin"},
    "gb-lmnn": {
        "L",
        "tree_offsets",
        "tree_left",
        "tree_right",
        "tree_feature",
        "tree_threshold",
        "tree_value",
    },
}


def _array_bytes(archive: zipfile.ZipFile, member: str, where: str) -> int:
    """Bytes the array in ``member`` would take, from its ``.npy`` header alone."""
    with archive.open(member) as handle:
        version = np.lib.format.read_magic(handle)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(handle)
        elif version in ((2, 0), (3, 0)):
            shape, _, dtype = np.lib.format.read_array_header_2_0(handle)
        else:
            raise InputError(f"{where}: unsupported array format {version}")
    if dtype.hasobject:
        raise InputError(f"{where}: array '{member}' holds objects, refusing")
    if any(not isinstance(n, int) or n < 0 for n in shape):
        raise InputError(f"{where}: array '{member}' has an invalid shape")
    return int(np.prod(shape, dtype=object)) * dtype.itemsize


def _read_archive(source: str | Path | bytes) -> dict[str, np.ndarray]:
    if isinstance(source, bytes | bytearray | memoryview):
        stream: Any = io.BytesIO(bytes(source))
        where = "metric data"
    else:
        path = Path(source)
        if not path.is_file():
            raise InputError(f"{path}: no such metric file")
        if path.stat().st_size > MAX_UNCOMPRESSED:
            raise InputError(f"{path}: metric file of {path.stat().st_size} bytes, refusing")
        stream = io.BytesIO(path.read_bytes())
        where = str(path)
    try:
        with zipfile.ZipFile(stream) as archive:
            members = archive.infolist()
            total = sum(info.file_size for info in members)
            if total <= MAX_UNCOMPRESSED:
                total = max(
                    total,
                    sum(
                        _array_bytes(archive, info.filename, where)
                        for info in members
                        if info.filename.endswith(".npy")
                    ),
                )
    except InputError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile):
        raise InputError(f"{where}: not a teachbot metric file (not an npz archive)") from None
    except Exception as exc:  # a member that is no .npy, a broken compressed stream
        raise InputError(f"{where}: unreadable metric file ({type(exc).__name__})") from None
    if total > MAX_UNCOMPRESSED:
        raise InputError(f"{where}: metric file expands to {total} bytes, refusing")
    stream.seek(0)
    try:
        with np.load(stream, allow_pickle=False) as archive:
            if not isinstance(archive, np.lib.npyio.NpzFile):
                raise InputError(f"{where}: not a teachbot metric file")
            return {name: archive[name] for name in archive.files}
    except InputError:
        raise
    except Exception as exc:  # ValueError for pickled objects, OSError / zip errors
        raise InputError(f"{where}: unreadable metric file ({exc})") from None


def _json_scalar(value: Any) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError("integer too long")
    return int(text)


def _no_constant(text: str) -> float:
    raise ValueError(f"{text} is not a number")


def _parse_header(raw: np.ndarray, where: str) -> dict[str, Any]:
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise InputError(f"{where}: the header must be UTF-8 bytes")
    if raw.size > MAX_HEADER_BYTES:
        raise InputError(f"{where}: the header has {raw.size} bytes (at most {MAX_HEADER_BYTES})")
    try:
        header = json.loads(
            raw.tobytes().decode("utf-8"), parse_int=_bounded_int, parse_constant=_no_constant
        )
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise InputError(f"{where}: the header is not JSON of a metric file") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise InputError(f"{where}: not a teachbot metric file")
    if header.get("version") != VERSION:
        raise InputError(f"{where}: unsupported metric file version {header.get('version')!r}")
    if not isinstance(header.get("kind"), str) or not isinstance(header.get("params"), dict):
        raise InputError(f"{where}: the header needs a 'kind' string and a 'params' object")
    sizes = header.get("block_sizes")
    if sizes is not None and not (
        isinstance(sizes, list)
        and 0 < len(sizes) <= MAX_BLOCKS
        and all(type(s) is int and s > 0 for s in sizes)
        and sum(sizes) <= MAX_FEATURES
    ):
        raise InputError(
            f"{where}: 'block_sizes' must be at most {MAX_BLOCKS} positive integers "
            f"summing to at most {MAX_FEATURES}"
        )
    for key, value in header["params"].items():
        ok = _json_scalar(value) or (
            key == "blocks" and isinstance(value, list) and all(type(v) is int for v in value)
        )
        if not ok:
            raise InputError(f"{where}: parameter '{key}' has an unexpected type")
    return header


def check_parameters(params: dict[str, Any], where: str) -> None:
    """Refuse hyperparameters of a saved metric outside `PARAMETER_RANGES`.

    Parameters
    ----------
    params : dict
        The header's ``params`` (without ``kind``).
    where : str
        What to name in the message (the file, or "metric data").

    Raises
    ------
    InputError
        A value of the wrong type, outside its range, or a parameter that cannot be saved.
    """
    for key, value in params.items():
        if key == "blocks":
            if value is not None and not (
                isinstance(value, list)
                and 0 < len(value) <= MAX_BLOCKS
                and all(type(v) is int and 0 < v <= MAX_FEATURES for v in value)
            ):
                raise InputError(f"{where}: parameter 'blocks' must be positive block sizes")
            continue
        if key == "features":
            if value not in FEATURES:
                raise InputError(
                    f"{where}: parameter 'features' must be one of {', '.join(FEATURES)}"
                )
            continue
        if key not in PARAMETER_RANGES:
            continue  # an unknown name is refused by the metric's constructor
        kind, low, high = PARAMETER_RANGES[key]
        if value is None and (kind is None or key in ("margin", "batch")):
            continue
        if kind is None:
            raise InputError(f"{where}: parameter '{key}' cannot be stored in a file")
        numeric = isinstance(value, int | float) and not isinstance(value, bool)
        if kind is int and type(value) is not int:
            raise InputError(f"{where}: parameter '{key}' must be an integer, got {value!r}")
        if not numeric or not np.isfinite(value) or not low <= value <= high:
            raise InputError(
                f"{where}: parameter '{key}' must be a number in [{low:g}, {high:g}], got {value!r}"
            )


def _check_map(arrays: dict[str, np.ndarray], where: str) -> None:
    """The learned map and tree outputs: bounded, and the map not all zero."""
    for name in ("L", "tree_value"):
        values = arrays.get(name)
        if values is None or values.size == 0:
            if name == "L" and values is not None:
                raise InputError(f"{where}: the map L is empty")
            continue
        largest = float(np.max(np.abs(values)))
        if largest > MAX_MAP_ENTRY:
            raise InputError(
                f"{where}: array '{name}' has an entry of {largest:.3g} (at most {MAX_MAP_ENTRY:g})"
            )
        if name == "L" and largest == 0:
            raise InputError(f"{where}: the map L is all zeros (every distance would be 0)")


def load_metric(source: str | Path | bytes) -> Metric:
    """A metric from a saved file (path) or its bytes; `InputError` if it is not one."""
    from teachbot.metrics.baselines import BASELINE_NAMES
    from teachbot.metrics.registry import make_metric

    where = "metric data" if isinstance(source, bytes | bytearray | memoryview) else str(source)
    arrays = _read_archive(source)
    if "header" not in arrays:
        raise InputError(f"{where}: not a teachbot metric file (no header)")
    header = _parse_header(arrays.pop("header"), where)
    kind = header["kind"]
    group = "baseline" if kind in BASELINE_NAMES else kind
    if group not in _ARRAY_KEYS:
        raise InputError(f"{where}: unknown metric kind '{kind}'")
    if set(arrays) != _ARRAY_KEYS[group]:
        raise InputError(f"{where}: unexpected arrays {sorted(arrays)} for a '{kind}' metric")
    for name, array in arrays.items():
        if array.dtype.kind not in "iuf" or (
            array.dtype.kind == "f" and not np.all(np.isfinite(array))
        ):
            raise InputError(f"{where}: array '{name}' must be finite numbers")
    _check_map(arrays, where)
    params = dict(header["params"])
    params.pop("kind", None)
    if kind in _FEATURE_KINDS:
        params.setdefault("features", "raw")
    check_parameters(params, where)
    try:
        metric = make_metric(kind, **params)
    except (TypeError, ValueError):
        raise InputError(f"{where}: unexpected parameters for a '{kind}' metric") from None
    sizes = header.get("block_sizes")
    if sizes is None:
        if group != "baseline":
            raise InputError(f"{where}: a learned metric needs 'block_sizes'")
        return metric
    metric.block_sizes_ = tuple(sizes)
    try:
        metric._restore({k: np.asarray(v) for k, v in arrays.items()})
    except (InputError, ValueError, TypeError, IndexError) as exc:
        raise InputError(f"{where}: {exc}") from None
    return metric


__all__ = ["FORMAT", "VERSION", "load_metric", "metric_to_bytes", "save_metric"]
