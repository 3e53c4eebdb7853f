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

#: The settings `make_metric` gives the learned kinds (the classes keep plain defaults).
#: Chosen for metrics that carry over to new objects: by 5-NN success on object-disjoint
#: VALIDATION partitions (a dataset of another seed, partitions of their own seed; never
#: the partitions `teachbot eval knn --protocol new-objects` reports), with
#: ``benchmarks/knn_new_objects_tuning.py`` (README "Metrics" has what each choice bought).
#: The pull towards the start (the scaled identity; ``prior_strength``) made LMNN, fitted
#: on ~130 scenes, stop losing to Euclidean on new objects; learning on the square roots
#: of the histograms (``features="sqrt"``: the map starts at the Hellinger distance, the
#: best baseline, instead of the Euclidean one) added about 3 points to LMNN on new objects
#: and 4 on random splits (validation).
TUNED_PARAMS: dict[str, dict[str, Any]] = {
    "lmnn": {
        "k": 5,
        "prior_strength": 10.0,
        "push_weight": 0.5,
        "margin": 2.0,
        "features": "sqrt",
    },
    "chi2-lmnn": {"k": 5, "prior_strength": 1.0},
    "gb-lmnn": {
        "k": 5,
        "lmnn_prior_strength": 10.0,
        "push_weight": 0.5,
        "margin": 2.0,
        "features": "sqrt",
        "max_depth": 3,
    },
}


def make_metric(name: str, **params: Any) -> Metric:
    """A new, unfitted metric of kind ``name`` (one of `METRIC_NAMES`) with ``params``.

    Learned kinds start from `TUNED_PARAMS`, which ``params`` override.
    """
    if name in BASELINE_NAMES:
        return baseline(name, **params)
    if name in LEARNED:
        return LEARNED[name](**{**TUNED_PARAMS.get(name, {}), **params})
    raise InputError(f"unknown metric '{name}' (known: {', '.join(METRIC_NAMES)})")
