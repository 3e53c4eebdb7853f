"""Saved metrics: an npz archive of numeric arrays plus a JSON header, never pickle.

A saved metric may come from someone else, so loading only parses: ``np.load`` with
``allow_pickle=False`` (object arrays are refused), a fixed set of array names per kind,
numeric dtypes, a size limit, and a header whose every field is type-checked.  Anything
else raises `InputError`.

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
from teachbot.metrics.base import Metric
from teachbot.metrics.saving import FORMAT, VERSION, metric_to_bytes, save_metric

# Uncompressed bytes a metric file may expand to (a GB-LMNN with thousands of trees is
# a few MB; this only stops archives built to exhaust memory).
MAX_UNCOMPRESSED = 256 * 1024 * 1024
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


def _read_archive(source: str | Path | bytes) -> dict[str, np.ndarray]:
    if isinstance(source, bytes | bytearray | memoryview):
        stream: Any = io.BytesIO(bytes(source))
        where = "metric data"
    else:
        path = Path(source)
        if not path.is_file():
            raise InputError(f"{path}: no such metric file")
        stream = io.BytesIO(path.read_bytes())
        where = str(path)
    try:
        with zipfile.ZipFile(stream) as archive:
            total = sum(info.file_size for info in archive.infolist())
    except zipfile.BadZipFile:
        raise InputError(f"{where}: not a teachbot metric file (not an npz archive)") from None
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


def _parse_header(raw: np.ndarray, where: str) -> dict[str, Any]:
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise InputError(f"{where}: the header must be UTF-8 bytes")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise InputError(f"{where}: the header is not JSON") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise InputError(f"{where}: not a teachbot metric file")
    if header.get("version") != VERSION:
        raise InputError(f"{where}: unsupported metric file version {header.get('version')!r}")
    if not isinstance(header.get("kind"), str) or not isinstance(header.get("params"), dict):
        raise InputError(f"{where}: the header needs a 'kind' string and a 'params' object")
    sizes = header.get("block_sizes")
    if sizes is not None and not (
        isinstance(sizes, list) and sizes and all(type(s) is int and s > 0 for s in sizes)
    ):
        raise InputError(f"{where}: 'block_sizes' must be a list of positive integers")
    for key, value in header["params"].items():
        ok = _json_scalar(value) or (
            key == "blocks" and isinstance(value, list) and all(type(v) is int for v in value)
        )
        if not ok:
            raise InputError(f"{where}: parameter '{key}' has an unexpected type")
    return header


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
    params = dict(header["params"])
    params.pop("kind", None)
    try:
        metric = make_metric(kind, **params)
    except TypeError:
        raise InputError(f"{where}: unexpected parameters for a '{kind}' metric") from None
    sizes = header["block_sizes"]
    if sizes is None:
        if group != "baseline":
            raise InputError(f"{where}: a learned metric needs 'block_sizes'")
        return metric
    metric.block_sizes_ = tuple(sizes)
    try:
        metric._restore({k: np.asarray(v) for k, v in arrays.items()})
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    return metric


__all__ = ["FORMAT", "VERSION", "load_metric", "metric_to_bytes", "save_metric"]
