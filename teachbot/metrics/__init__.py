"""Distances between scene descriptors: fixed baselines and metrics learned from labels.

One interface for all (ARCHITECTURE.md §metrics): ``fit(X, Y) -> self`` with ``Y`` an N×N
matrix of 1 / 0 / NaN (missing), ``transform(X)`` for the learned ones, ``pairwise(A, B)``,
``kneighbors(X, X_ref, k, exclude_self=False)``, ``save(path)`` / ``to_bytes()`` and
`load_metric`.
"""

from __future__ import annotations

from teachbot.metrics.base import Metric, Reference
from teachbot.metrics.baselines import BASELINE_NAMES, Baseline, baseline
from teachbot.metrics.chi2_lmnn import Chi2LMNN
from teachbot.metrics.gb_lmnn import GBLMNN
from teachbot.metrics.io import load_metric
from teachbot.metrics.lmnn import LMNN
from teachbot.metrics.registry import (
    DISPLAY_NAMES,
    LEARNED,
    METRIC_NAMES,
    TUNED_PARAMS,
    make_metric,
)

__all__ = [
    "BASELINE_NAMES",
    "DISPLAY_NAMES",
    "GBLMNN",
    "LEARNED",
    "LMNN",
    "METRIC_NAMES",
    "TUNED_PARAMS",
    "Baseline",
    "Chi2LMNN",
    "Metric",
    "Reference",
    "baseline",
    "load_metric",
    "make_metric",
]
