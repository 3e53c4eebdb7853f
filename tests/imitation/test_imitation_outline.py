"""A container's opening and how much of it an object covers, how much of an object hangs
beyond the reference (`teachbot.imitation.outline`), and both kept by the search as the
demos showed them (`teachbot.imitation.contact.DemoContacts`)."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.geometry import Pose, load_model
from teachbot.imitation.contact import Contact, DemoContacts, pose_contact, scene_contact
from teachbot.imitation.outline import outline_shares, reference_opening
from teachbot.scene import Placement, Scene

BOWL_RIM = 0.071  # the large bowl is 7 cm high; a lid on it rests a millimetre above


@pytest.fixture(scope="module")
def bowl():
    return load_model("builtin:bowl_large")


@pytest.fixture(scope="module")
def lid():
    return load_model("builtin:pot_lid")  # 21 cm across, the bowl's opening 18.9 cm


def covered(reference, obj, at) -> float:
    return outline_shares(reference, obj, Pose(np.array(at, dtype=float)))[0]


def overhang(reference, obj, at) -> float:
    return outline_shares(reference, obj, Pose(np.array(at, dtype=float)))[1]


def test_a_bowl_has_an_opening_a_box_and_a_board_none(bowl, box):
    opening = reference_opening(bowl)
    assert len(opening.cells) > 100 and 3 <= len(opening.corners) <= len(opening.cells)
    radius = np.linalg.norm(opening.corners, axis=1).max()
    assert 0.09 < radius < 0.10  # the opening (18.9 cm across) and 5 mm of rim
    assert reference_opening(box).empty
    assert reference_opening(load_model("builtin:cutting_board")).empty


def test_a_centred_lid_covers_an_off_centre_one_does_not(bowl, lid):
    assert covered(bowl, lid, [0.0, 0.0, BOWL_RIM]) == 1.0
    assert 0.8 < covered(bowl, lid, [0.02, 0.0, BOWL_RIM]) < 1.0
    # One centimetre off, the lid's edge (10.5 cm out) no longer reaches round the rim.
    assert covered(bowl, lid, [0.01, 0.0, BOWL_RIM]) < 1.0
    # In the bowl, beside it, or on a box: not over an opening.
    can = load_model("builtin:soda_can")
    assert np.isnan(covered(bowl, can, [0.0, 0.0, 0.01]))
    assert np.isnan(covered(bowl, lid, [0.4, 0.0, 0.001]))
    assert np.isnan(covered(load_model("builtin:box"), lid, [0.0, 0.0, 0.1]))


def test_scene_contacts_read_the_covering_of_a_standing_reference(bowl, lid):
    def scene(x: float) -> Scene:
        at = np.array([0.3, 0.2, 0.0])
        return Scene(
            "s",
            Placement("builtin:bowl_large", Pose(at)),
            Placement("builtin:pot_lid", Pose(at + np.array([x, 0.0, BOWL_RIM]))),
        )

    assert scene_contact(scene(0.0)).covered == 1.0
    assert scene_contact(scene(0.025)).covered < 1.0
    assert pose_contact(bowl, lid, Pose(np.array([0.0, 0.0, BOWL_RIM]))).covered == 1.0


def test_demos_that_covered_keep_only_poses_that_cover():
    on_a_box = Contact("reference", 0.001, 1.0)  # over no opening: NaN
    lid_on_pot = Contact("reference", 0.001, 1.0, covered=1.0)
    demos = DemoContacts.of([on_a_box] * 5 + [lid_on_pot])
    assert demos.covering
    assert demos.matches(Contact("reference", 0.002, 1.0, covered=1.0))
    assert not demos.matches(Contact("reference", 0.002, 1.0, covered=0.95))
    assert demos.matches(Contact("reference", 0.002, 1.0))  # on a box: nothing to cover
    # One demo over an opening that did not cover it: the search does not ask for covering.
    half = Contact("reference", 0.001, 1.0, covered=0.6)
    assert not DemoContacts.of([on_a_box, lid_on_pot, half]).covering
    assert not DemoContacts.of([on_a_box] * 3).covering


def test_the_overhang_is_the_share_of_the_outline_beyond_the_reference(box, cylinder):
    # The box is 0.2 × 0.15 × 0.1 m, the cylinder 0.08 m across.
    on_top = 0.101
    assert overhang(box, cylinder, [0.0, 0.0, on_top]) == 0.0
    half = overhang(box, cylinder, [0.1, 0.0, on_top])
    assert half == pytest.approx(0.5, abs=0.05)  # centred on the box's short edge
    assert half < overhang(box, cylinder, [0.11, 0.0, on_top]) < 1.0
    assert np.isnan(overhang(box, cylinder, [0.2, 0.0, 0.001]))  # beside it


def test_demos_that_hung_over_keep_only_poses_that_hang_as_far():
    over = [Contact("reference", 0.001, 1.0, overhang=h) for h in (0.2, 0.3, 0.4)]
    demos = DemoContacts.of([*over, Contact("table", 0.05)])
    assert demos.overhangs == (0.2, 0.4)
    assert demos.matches(Contact("reference", 0.002, 1.0, overhang=0.25))
    assert not demos.matches(Contact("reference", 0.002, 1.0, overhang=0.0))  # on top
    assert demos.matches(Contact("reference", 0.002, 1.0, overhang=0.19))  # within 10 %
    assert not demos.matches(Contact("reference", 0.002, 1.0, overhang=0.17))
    assert not demos.matches(Contact("reference", 0.002, 1.0, overhang=0.7))
    # Over an opening the overhang is the lid's size: neither counted nor checked.
    lid = Contact("reference", 0.001, 1.0, covered=1.0, overhang=0.9)
    assert DemoContacts.of([*over, lid]).overhangs == (0.2, 0.4)
    assert demos.matches(Contact("reference", 0.002, 1.0, covered=0.99, overhang=0.7))
    # None of them rested over the reference's top: any overhang.
    beside = DemoContacts.of([Contact("reference", 0.001, 1.0)])
    assert beside.matches(Contact("reference", 0.002, 1.0, overhang=0.7))
