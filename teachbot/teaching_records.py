"""What a teaching session hands out: its queries, its decision, the summary of what it
saved, and the answer values (yes, no, `SKIPPED`) with their stored form."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

from teachbot.scene import Scene


class _Skipped:
    """The answer of a skipped query (a singleton, distinct from True / False / None)."""

    _instance = None

    def __new__(cls) -> _Skipped:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "SKIPPED"

    def __bool__(self) -> bool:
        raise TypeError("SKIPPED is neither yes nor no; compare with `is SKIPPED`")


SKIPPED: Final = _Skipped()

_TO_DB = {True: "yes", False: "no"}
ANSWERS_FROM_DB = {"yes": True, "no": False, "skipped": SKIPPED, None: None}


def answer_to_db(answer: Any) -> str | None:
    """An answer as the database stores it: "yes", "no", "skipped" or NULL."""
    if answer is SKIPPED:
        return "skipped"
    if answer is None:
        return None
    return _TO_DB[bool(answer)]


@dataclass(frozen=True)
class Query:
    """One neighbour asked of the teacher.

    Attributes
    ----------
    index : position in asking order.
    demo_index : the demo it was retrieved for (first).
    scene_id, scene : the neighbour scene of D.
    rank : 0-based rank among that demo's neighbours.
    distance : its prior-metric distance to that demo.
    answer : True (yes), False (no), None (unanswered) or `SKIPPED`.
    """

    index: int
    demo_index: int
    scene_id: int
    scene: Scene
    rank: int
    distance: float
    answer: Any


@dataclass(frozen=True)
class Decision:
    """Which metric the session uses: the prior (ε_NN ≥ 0.77) or a local one."""

    eps_nn: float
    use_prior: bool
    metric: Any
    metric_id: int


@dataclass(frozen=True)
class Summary:
    """What `TeachingSession.finish` added to the database."""

    session_id: int
    relation: str
    demo_ids: list[int]
    eps_nn: float | None
    decision: str | None
    metric_id: int | None
    score: float | None
    labels: dict[str, int]  # source → labels of this session now in Y
