"""`search_pose(stage=...)`: the phases after the last described pose, and a prompt cancel."""

from __future__ import annotations

import threading

from teachbot.imitation import SearchOptions, SearchStage, search_pose
from tests.imitation.helpers import COARSE


def test_stages_name_every_phase_in_order(box, cylinder, euclidean, on_top_descriptor):
    stages: list[SearchStage] = []
    result = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=4, top=3, upright_yaws=2, require_support=True),
        stage=stages.append,
    )
    phases = [s.phase for s in stages]
    assert phases[0] == "grid" and "upright" in phases and "feasible" in phases
    assert phases.index("upright") > phases.index("feasible")  # the grid's walk comes first
    walk = [s for s in stages if s.phase == "feasible"]
    assert all(s.done <= s.total and s.found <= s.wanted for s in walk)
    assert sum(1 for s in walk) == result.checked  # told before each pose checked
    assert walk[-1].found <= walk[-1].wanted


def test_cancel_stops_the_feasibility_walk_at_the_next_pose(
    box, cylinder, euclidean, on_top_descriptor
):
    cancel = threading.Event()
    seen: list[SearchStage] = []

    def stage(s: SearchStage) -> None:
        seen.append(s)
        if s.phase == "feasible" and s.done == 3:
            cancel.set()  # as the teacher's esc does, from another thread

    result = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=4, top=50, upright_yaws=2, require_support=True),
        cancel=cancel,
        stage=stage,
    )
    assert result.cancelled
    assert result.checked == 4  # the pose being checked when esc came, no more
    assert "upright" not in [s.phase for s in seen]
