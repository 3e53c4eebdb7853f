"""The metric kinds by name: `make_metric` and the names and display names of each kind."""

from __future__ import annotations

from typing import Any

from teachbot.errors import InputError
from teachbot.metrics.base import Metric
from teachbot.metrics.baselines import BASELINE_NAMES, baseline
from teachbot.metrics.chi2_lmnn import Chi2LMNN
from teachbot.metrics.gb_lmnn import GBLMNN
from teachbot.metrics.lmnn import LMNN

# In the order of the paper's Table I.
METRIC_NAMES: tuple[str, ...] = (
    "euclidean",
    "kl",
    "correlation",
    "chi2",
    "bhattacharyya",
    "js",
    "chi2-lmnn",
    "lmnn",
    "gb-lmnn",
)
DISPLAY_NAMES: dict[str, str] = {
    "euclidean": "Euclidean",
    "kl": "KL",
    "correlation": "Correlation",
    "chi2": "Chi2",
    "bhattacharyya": "Bhattacharyya",
    "js": "JS",
    "chi2-lmnn": "Chi2-LMNN",
    "lmnn": "LMNN",
    "gb-lmnn": "GB-LMNN",
}
LEARNED: dict[str, type[Metric]] = {"lmnn": LMNN, "chi2-lmnn": Chi2LMNN, "gb-lmnn": GBLMNN}


def make_metric(name: str, **params: Any) -> Metric:
    """A new, unfitted metric of kind ``name`` (one of `METRIC_NAMES`) with ``params``."""
    if name in BASELINE_NAMES:
        return baseline(name, **params)
    if name in LEARNED:
        return LEARNED[name](**params)
    raise InputError(f"unknown metric '{name}' (known: {', '.join(METRIC_NAMES)})")
