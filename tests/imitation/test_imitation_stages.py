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


def test_a_cancel_mid_settling_ends_the_search_within_a_second(
    box, cylinder, euclidean, monkeypatch
):
    """Esc while a pose is being lowered onto its support: the drop stops at its next
    collision check.  Each check is made to take 50 ms, so settling one pose from high up
    (a 30 cm drop in 5 mm steps, then bisections) takes seconds when the drop is not
    cooperative."""
    import time

    import numpy as np

    from teachbot.descriptor import describe
    from teachbot.geometry import Pose
    from teachbot.imitation import physics

    high = Pose(np.array([0.0, 0.0, 0.30]))  # demos of a cylinder high above the box
    demo = describe(box.downsampled(0.03), high.apply(cylinder.downsampled(0.03)))[None]
    cancel = threading.Event()
    walking, calls, cancelled_at = threading.Event(), [], []
    collide = physics.in_collision

    def slow_collision(*args):
        time.sleep(0.05)
        if walking.is_set():
            calls.append(1)
            if len(calls) == 3 and not cancel.is_set():  # inside a drop: is_free, 2 steps
                cancelled_at.append(time.perf_counter())
                cancel.set()
        return collide(*args)

    monkeypatch.setattr(physics, "in_collision", slow_collision)

    def stage(s: SearchStage) -> None:
        if s.phase == "feasible":
            walking.set()

    options = SearchOptions(
        grid=COARSE, rotations=1, top=50, require_support=True, support_tolerance=0.3
    )
    done = {}

    def run() -> None:
        done["result"] = search_pose(
            demo, euclidean, box, cylinder, options, cancel=cancel, stage=stage
        )
        done["at"] = time.perf_counter()

    thread = threading.Thread(target=run)
    thread.start()
    thread.join(120)
    assert not thread.is_alive() and cancelled_at
    assert done["result"].cancelled
    assert done["at"] - cancelled_at[0] < 1.0
    assert len(calls) <= 4  # at most the check running when the cancel came, and one more
