"""classify_relation / classify_pose on hand-made scenes, positive and negative."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.datasets import classify_pose, classify_relation
from teachbot.datasets.placement import tilt_matrix, yaw_matrix
from teachbot.geometry import Pose, load_model
from teachbot.scene import Placement, Scene


def model(name):
    return load_model(f"builtin:{name}")


def pose(x=0.0, y=0.0, z=0.0, rotation=None):
    rotation = np.eye(3) if rotation is None else rotation
    return Pose.from_rotation_matrix(rotation, [x, y, z])


def classify(ref, obj, p):
    return classify_pose(model(ref), model(obj), p)


SHOE_TOP = 0.115  # shoe box: 0.32 x 0.19 x 0.115
LIE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def test_on_top_and_its_variants():
    assert classify("shoe_box", "soda_can", pose(0.02, 0.01, SHOE_TOP + 0.002)) == "on_top"
    # the can's 3.3 cm radius over the box's (0.16, 0.095) corner
    assert classify("shoe_box", "soda_can", pose(0.145, 0.08, SHOE_TOP + 0.002)) == "on_top_corner"
    assert classify("shoe_box", "tea_box", pose(0.0, 0.08, SHOE_TOP + 0.002)) == "over_the_edge"
    assert classify("shoe_box", "soda_can", pose(0.0, 0.0, SHOE_TOP + 0.035, LIE)) == "lying_on_top"
    upside_down = np.diag([1.0, -1.0, -1.0])
    assert (
        classify("shoe_box", "cup", pose(0.0, 0.0, SHOE_TOP + 0.092, upside_down))
        == "upside_down_on_top"
    )


def test_on_top_of_an_open_container_means_on_its_rim():
    # the box's own lid (skirt down) on the small open box (0.16 x 0.12 x 0.07)
    assert classify("small_open_box", "small_box_lid", pose(0.0, 0.0, 0.071 - 0.02 + 0.004)) is None
    assert classify("small_open_box", "small_box_lid", pose(0.0, 0.0, 0.07 + 0.002)) == "on_top"
    # a lid too small for the pot falls in: not on top
    assert classify("pot", "small_plate", pose(0.0, 0.0, 0.132)) is None


def test_not_on_top_when_floating_or_unsupported():
    assert classify("shoe_box", "soda_can", pose(0.0, 0.0, SHOE_TOP + 0.05)) is None  # floating
    # centre of mass beyond the edge: it would fall
    assert classify("shoe_box", "soda_can", pose(0.175, 0.0, SHOE_TOP + 0.002)) is None
    # tilted 35° on the top face: neither standing nor lying
    assert (
        classify("shoe_box", "soda_can", pose(0.0, 0.0, SHOE_TOP + 0.02, tilt_matrix(0.6, 0.0)))
        is None
    )


def test_intersecting_is_nothing():
    assert classify("shoe_box", "soda_can", pose(0.0, 0.0, 0.05)) is None


def test_inside_and_not_inside():
    assert classify("pot", "soda_can", pose(0.0, 0.0, 0.007)) == "inside"
    # a tall bottle standing in the pot: its centroid is above the rim
    assert classify("drawer", "oil_bottle", pose(0.0, 0.0, 0.010)) is None
    # a saucer resting on the rim of a cup is on top of it, not inside
    assert classify("cup", "small_plate", pose(0.0, 0.0, 0.092)) == "on_top"


def test_spoon_leaning_in_a_cup_is_inside_inclined():
    from teachbot.datasets.placement import ContactSearch

    cup, spoon = model("cup"), model("spoon")
    search = ContactSearch(cup, spoon)
    rotation = tilt_matrix(np.radians(30.0), 0.0)
    # foot on the floor near the -x wall, slid toward +x until the spoon touches the rim
    start = np.array([-0.025, 0.0, 0.006 - search.lowest(rotation)])
    moved, touched = search.move_to_contact(rotation, start, np.array([1.0, 0.0, 0.0]), 0.1, 0.001)
    assert touched
    assert classify("cup", "spoon", Pose.from_rotation_matrix(rotation, moved)) == "inside_inclined"
    # tilted 15° on its foot in the middle of the cup, touching nothing else: it would fall
    upright_ish = tilt_matrix(np.radians(15.0), 0.0)
    middle = np.array([-0.01, 0.0, 0.006 - search.lowest(upright_ish)])
    assert not search.collides(upright_ish, middle)
    assert classify("cup", "spoon", Pose.from_rotation_matrix(upright_ish, middle)) is None


def test_next_to_far_and_too_far():
    gap = 0.05
    can_on_table = 0.001
    x = 0.16 + 0.033 + gap
    assert classify("shoe_box", "soda_can", pose(x, 0.0, can_on_table)) == "next_to"
    assert classify("shoe_box", "soda_can", pose(x + 0.15, 0.0, can_on_table)) == "next_to_far"
    assert classify("shoe_box", "soda_can", pose(x + 0.6, 0.0, can_on_table)) is None
    # hovering beside it is not next to (not on the table)
    assert classify("shoe_box", "soda_can", pose(x, 0.0, 0.05)) is None
    assert classify("shoe_box", "soda_can", pose(x, 0.0, 0.035, LIE)) == "lying_next_to"


def test_inclined_needs_contact():
    from teachbot.datasets.placement import ContactSearch

    box, bottle = model("shoe_box"), model("oil_bottle")
    search = ContactSearch(box, bottle)
    rotation = tilt_matrix(np.radians(25.0), np.pi)  # top toward the box (at -x)
    start = np.array([0.45, 0.0, 0.001 - search.lowest(rotation)])
    moved, touched = search.move_to_contact(rotation, start, np.array([-1.0, 0.0, 0.0]), 0.5, 0.001)
    assert touched
    assert (
        classify("shoe_box", "oil_bottle", Pose.from_rotation_matrix(rotation, moved)) == "inclined"
    )
    away = moved + np.array([0.03, 0.0, 0.0])
    assert (
        classify("shoe_box", "oil_bottle", Pose.from_rotation_matrix(rotation, away)) != "inclined"
    )


def test_classify_relation_works_in_world_coordinates():
    heading = yaw_matrix(1.1)
    ref_pose = Pose.from_rotation_matrix(heading, [0.3, -0.2, 0.0])
    local = pose(0.02, 0.01, SHOE_TOP + 0.002)
    scene = Scene(
        "hand_made",
        Placement("builtin:shoe_box", ref_pose),
        Placement("builtin:soda_can", ref_pose.compose(local)),
    )
    assert classify_relation(scene) == "on_top"


@pytest.mark.parametrize("tilt_deg", [10.0])
def test_tilted_reference_is_handled(tilt_deg):
    # reference not gravity-aligned (as in imported data): measured in its tilted form
    tilt = tilt_matrix(np.radians(tilt_deg), 0.0)
    scene = Scene(
        "tilted",
        Placement("builtin:pot", Pose.from_rotation_matrix(tilt, [0.0, 0.0, 0.02])),
        Placement(
            "builtin:soda_can",
            Pose.from_rotation_matrix(tilt, tilt @ [0.0, 0.0, 0.007] + [0, 0, 0.02]),
        ),
    )
    assert classify_relation(scene) in ("inside", "inside_inclined")
