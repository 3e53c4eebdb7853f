"""The local metric of a teaching session: the prior refined on D* (paper §6.1).

The paper learns the local metric afresh on D* = D′ ∪ D_NN, a few dozen scenes.  A full
map fitted to so few scenes follows them too closely: measured with `teachbot eval
generalize`, a fresh local LMNN ranked the new objects' candidate poses worse than the
prior it replaced.  Here the local metric starts from the prior and is pulled towards it
(``prior_strength``), so it moves only as far as the teacher's answers insist; the
learned kinds all support this (`LMNN`, `Chi2LMNN`: ``init`` and ``prior_strength``;
`GBLMNN`: the same for its map, plus a few trees boosted on D* after the prior's).
Baselines have nothing to learn and are returned as they are.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from teachbot.metrics.base import Metric

#: s of the pull towards the prior (see `LMNN`); chosen with `teachbot eval generalize`.
LOCAL_PRIOR_STRENGTH = 10.0
#: Trees a local GB-LMNN adds to the prior's.
LOCAL_TREES = 10


def fit_local_metric(
    prior: Metric,
    X: Any,
    Y: Any,
    prior_strength: float = LOCAL_PRIOR_STRENGTH,
    random_state: int = 0,
) -> Metric:
    """A metric of the prior's kind fitted on (X, Y), starting from and pulled to ``prior``.

    Parameters
    ----------
    prior : fitted metric
        The prior metric of the database.
    X : (N*, K) array
        Descriptors of D*.
    Y : (N*, N*) array
        Y* (1 / 0 / NaN).
    prior_strength : float
        0 reproduces a warm-started but otherwise free fit.
    random_state : int
        Seed of the kinds that have one (GB-LMNN's trees).

    Returns
    -------
    Metric
        A new fitted metric (the prior itself for the baselines).
    """
    from teachbot.metrics import make_metric

    if not getattr(prior, "_needs_fit", True):
        return prior
    local = make_metric(prior.name)
    params = prior.get_params()
    available = local.get_params()
    # The prior's own settings (k, margin, ...) carry over; its fit-time inputs do not.
    settings = {
        key: value
        for key, value in params.items()
        if key in available and key not in ("init", "linear", "prior_strength")
    }
    settings.update(init=prior, prior_strength=prior_strength)
    if "n_estimators" in available:
        settings["n_estimators"] = LOCAL_TREES
        settings["min_samples_leaf"] = max(1, min(settings.get("min_samples_leaf", 1), len(X) // 4))
    if "random_state" in available:
        settings["random_state"] = random_state
    local.set_params(**settings)
    return local.fit(np.asarray(X, dtype=float), Y)
