"""Writing a metric: the npz archive of its arrays with a JSON header (`teachbot.metrics.io`
reads it back).  Apart from `io` so that `Metric.save` needs nothing that needs `Metric`.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from teachbot.metrics.base import Metric

FORMAT = "teachbot-metric"
VERSION = 1


def _header(metric: Metric) -> dict[str, Any]:
    params = metric.get_params(deep=False)
    if params.get("blocks") is not None:
        params["blocks"] = [int(b) for b in params["blocks"]]
    sizes = metric.block_sizes
    return {
        "format": FORMAT,
        "version": VERSION,
        "kind": metric.name,
        "params": params,
        "block_sizes": None if sizes is None else [int(s) for s in sizes],
    }


def _plain(value: Any) -> Any:
    """numpy scalars in parameters as plain JSON numbers."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"parameter value {value!r} cannot be saved")


def metric_to_bytes(metric: Metric) -> bytes:
    """The npz content of ``metric`` (a learned metric must be fitted)."""
    if metric.block_sizes is None and metric._needs_fit:
        raise RuntimeError(f"{type(metric).__name__} is not fitted; nothing to save")
    header = json.dumps(_header(metric), sort_keys=True, default=_plain).encode("utf-8")
    arrays = metric._arrays() if metric.block_sizes is not None else {}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=np.frombuffer(header, dtype=np.uint8), **arrays)
    return buffer.getvalue()


def save_metric(metric: Metric, path: str | Path) -> Path:
    """Write ``metric`` to ``path``; returns the path."""
    path = Path(path)
    path.write_bytes(metric_to_bytes(metric))
    return path
