"""The oracle's score of the best placement in ``teachbot eval generalize --feedback``.

At each step of the generalization experiment the session's metric ranks the relation's
candidate poses between the two new objects; with feedback, the oracle scores the best
ranked candidate as a teacher would score a placement: good when the dataset's relation
check says the candidate realises the relation (the candidates carry that verdict), wrong
otherwise.  The score goes through `TeachingSession.score`, so the placement becomes a scene
with labels to the demos (`teachbot.placements`) and joins the database when the session is
saved, like a teacher's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from teachbot.placements import GOOD, WRONG

FEEDBACK_SUFFIX = "+feedback"


def variant_name(kind: str, feedback: bool) -> str:
    """The name a run's records carry: the metric kind, with `FEEDBACK_SUFFIX` under feedback."""
    return f"{kind}{FEEDBACK_SUFFIX}" if feedback else kind


def base_kind(name: str) -> str:
    """The metric kind of a variant name."""
    return name.removesuffix(FEEDBACK_SUFFIX)


def oracle_feedback(
    session,
    metric_id: int,
    reference_model: str,
    object_model: str,
    poses: Sequence,
    losses: np.ndarray,
    correct: np.ndarray,
) -> bool:
    """Place the best-ranked candidate and score it as the oracle; returns whether it was good.

    Parameters
    ----------
    session : teachbot.teaching.TeachingSession
        Decided, not finished.
    metric_id : the metric that ranked the candidates.
    reference_model, object_model : model specs of the new objects.
    poses : the candidates' poses (relative to the upright reference at the origin).
    losses : (C,) their losses under the session's metric.
    correct : (C,) the relation check's verdict per candidate.
    """
    best = int(np.argmin(losses))
    good = bool(correct[best])
    session.record_placement(
        reference_model, object_model, poses[best], float(losses[best]), True, metric_id
    )
    session.score(GOOD if good else WRONG)
    return good
