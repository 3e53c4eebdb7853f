"""Which library pair the app offers for a placement: shapes compared by a few facts."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.datasets.resemblance import (
    FLAG_COST,
    MIN_TOP_AREA,
    Candidate,
    DemoPair,
    ShapeFacts,
    posed_shape_facts,
    rank_pairs,
    unlikeness,
)


def facts(x: float, y: float, z: float, top: float, flat: bool = True, hollow: bool = False):
    return ShapeFacts(np.array([x, y, z]), top, flat, hollow)


BOX = facts(0.2, 0.15, 0.05, 0.03)
CAN = facts(0.07, 0.07, 0.12, 0.004)


def test_unlikeness_is_zero_for_equal_facts_symmetric_and_in_log_ratios():
    assert unlikeness(BOX, BOX) == 0.0
    assert unlikeness(BOX, CAN) == pytest.approx(unlikeness(CAN, BOX))
    double = facts(0.4, 0.3, 0.1, 0.12)
    assert unlikeness(BOX, double) == pytest.approx(3 * np.log(2) + 0.5 * np.log(4))
    hollow = facts(0.2, 0.15, 0.05, 0.03, flat=False, hollow=True)
    assert unlikeness(BOX, hollow) == pytest.approx(2 * FLAG_COST)


def test_a_knob_is_no_top_face():
    from teachbot.geometry import load_model

    lid = posed_shape_facts(load_model("builtin:pot_lid"))
    book = posed_shape_facts(load_model("builtin:book"))
    assert lid.top_area < 0.1 * book.top_area
    assert lid.top_area >= MIN_TOP_AREA


def candidate(name: str, family: str, kind: str, shape: ShapeFacts) -> Candidate:
    return Candidate(f"builtin:{name}", family, kind, shape)


def test_pairs_rank_by_the_closest_demo_in_distinct_families_with_costs_for_shown_ones():
    demo = DemoPair(BOX, CAN, "box", "can")
    near_box = candidate("box_a", "a", "box", facts(0.21, 0.15, 0.05, 0.03))
    far_box = candidate("box_b", "b", "box", facts(0.4, 0.3, 0.2, 0.1))
    near_can = candidate("can_c", "c", "can", facts(0.07, 0.07, 0.11, 0.004))
    same = candidate("box_a2", "a", "box", BOX)  # the near box's family, another spec
    pool = [far_box, near_box, near_can, same]

    ranked = rank_pairs([demo], pool, excluded=lambda c: False, shown=lambda c: False)
    assert ranked[0][1:] in {
        ("builtin:box_a", "builtin:can_c"),
        ("builtin:box_a2", "builtin:can_c"),
    }
    assert all(
        {r, o} != {"builtin:box_a", "builtin:box_a2"} for _, r, o in ranked
    )  # one family per pair
    assert [row[0] for row in ranked] == sorted(row[0] for row in ranked)

    excluded = rank_pairs([demo], pool, excluded=lambda c: c.family == "a", shown=lambda c: False)
    assert excluded[0][1:] == ("builtin:box_b", "builtin:can_c")

    shown = rank_pairs(
        [demo], pool, excluded=lambda c: c.spec == "builtin:box_a2", shown=lambda c: c.family == "a"
    )
    best = {(r, o): cost for cost, r, o in shown}
    plain = {(r, o): cost for cost, r, o in ranked}
    key = ("builtin:box_a", "builtin:can_c")
    assert best[key] == pytest.approx(plain[key] + 0.5)


def test_a_pair_takes_its_best_demo():
    lying = DemoPair(facts(0.25, 0.08, 0.08, 0.02), CAN, "box", "can")
    flat = DemoPair(BOX, CAN, "box", "can")
    box = candidate("box_a", "a", "box", facts(0.25, 0.08, 0.08, 0.02))
    can = candidate("can_c", "c", "can", CAN)
    cost = rank_pairs([flat, lying], [box, can], lambda c: False, lambda c: False)
    assert cost[0][0] == pytest.approx(0.0)
