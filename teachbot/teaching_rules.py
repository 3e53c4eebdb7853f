"""The rules of a teaching session (paper §6.1, DESIGN.md §6) as pure functions.

`teachbot.teaching.TeachingSession` applies them to a stored session; they are apart so
that each can be read and tested on its own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from teachbot.errors import InputError

NEIGHBOURS = 8  # Q, neighbours retrieved per demo (paper §6.1)
EPS_STAR_PERCENT = 77  # ε*: the prior is kept when ε_NN ≥ 77 %
SCORES = (0.0, 0.5, 1.0)


def keeps_prior(yes: int, answered: int) -> bool:
    """ε_NN = yes / answered ≥ 0.77, decided on integers (exactly 77 % keeps the prior)."""
    if answered <= 0:
        raise InputError("no neighbour was answered yes or no: ε_NN is undefined")
    return yes * 100 >= EPS_STAR_PERCENT * answered


def round_robin(
    neighbour_ids: np.ndarray, distances: np.ndarray
) -> list[tuple[int, int, int, float]]:
    """Order D_NN for asking: by rank, then by demo; each scene once (at its first occurrence).

    Parameters
    ----------
    neighbour_ids : (D, Q) scene ids, row d the neighbours of demo d, nearest first.
    distances : (D, Q) their distances under the prior.

    Returns
    -------
    list of (demo_index, scene_id, rank, distance)
    """
    order, seen = [], set()
    demos, ranks = neighbour_ids.shape
    for rank in range(ranks):
        for demo in range(demos):
            scene_id = int(neighbour_ids[demo, rank])
            if scene_id not in seen:
                seen.add(scene_id)
                order.append((demo, scene_id, rank, float(distances[demo, rank])))
    return order


def local_similarity(demo_count: int, answers: Sequence[bool]) -> np.ndarray:
    """Y* of the local problem over D* = the demos followed by the answered neighbours.

    demo–demo 1; demo–neighbour = the answer; neighbour–neighbour by transitivity:
    yes,yes → 1; yes,no → 0; no,no → 1 (the paper's fill-in, for the local problem only).
    The matrix is completely specified (no NaN), diagonal 1.
    """
    yes = np.array([bool(a) for a in answers], dtype=bool)
    n = demo_count + len(yes)
    Y = np.ones((n, n))
    neighbours = slice(demo_count, n)
    Y[:demo_count, neighbours] = yes[None, :]
    Y[neighbours, :demo_count] = yes[:, None]
    Y[neighbours, neighbours] = (yes[:, None] == yes[None, :]).astype(float)
    return Y


def implied_labels(answers: Mapping[int, bool]) -> list[tuple[int, int, int]]:
    """Labels between neighbours that the answers imply and that are valid in the global Y.

    yes,yes → 1 (both show the new relation); yes,no → 0.  no,no implies nothing: two scenes
    that both differ from the new relation may differ from each other too.

    Parameters
    ----------
    answers : scene id → answer (yes = True), answered neighbours only.
    """
    items = sorted(answers.items())
    labels = []
    for index, (j, yes_j) in enumerate(items):
        for k, yes_k in items[index + 1 :]:
            if yes_j and yes_k:
                labels.append((j, k, 1))
            elif yes_j != yes_k:
                labels.append((j, k, 0))
    return labels
