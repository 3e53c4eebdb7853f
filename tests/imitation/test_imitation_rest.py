"""Rest poses, leaning and contacts (`teachbot.imitation.rest`, `teachbot.imitation.contact`)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teachbot.errors import InputError
from teachbot.geometry import Pose, distance, load_model
from teachbot.imitation import SearchOptions, search_pose
from teachbot.imitation.contact import (
    GAP_TOLERANCE,
    Contact,
    DemoContacts,
    pose_contact,
    scene_contact,
)
from teachbot.imitation.rest import (
    LEAN_GAP,
    REST_CLEARANCE,
    height_map,
    lean_pose,
    rest_heights,
    rest_rotations,
)
from teachbot.scene import Placement, Scene
from tests.imitation.helpers import COARSE


@pytest.fixture(scope="module")
def cup():
    return load_model("builtin:cup")


def test_height_map_reads_the_top_the_bottom_and_the_table(box, cup):
    top = height_map(box).at(np.array([[0.0, 0.0], [0.09, 0.06], [0.15, 0.0]]))
    assert top == pytest.approx([0.10, 0.10, 0.0], abs=1e-6)
    inside = height_map(cup).at(np.array([[0.0, 0.0], [0.2, 0.2]]))
    assert 0.0 < inside[0] < 0.02 and inside[1] == 0.0  # the cup's bottom, the table


def test_rest_heights_on_the_box_beside_it_and_in_the_cup(box, cylinder, cup):
    upright = rest_rotations([0.0])[:1]
    xy = np.array([[0.0, 0.0], [0.20, 0.0]])
    on_box, beside = rest_heights(height_map(box), cylinder, upright, xy)[0]
    assert on_box == pytest.approx(0.10 + REST_CLEARANCE, abs=1e-6)
    assert beside == pytest.approx(REST_CLEARANCE, abs=1e-6)
    can = load_model("builtin:soda_can")  # 6.6 cm across, the cup's opening 7.2 cm
    (in_cup,) = rest_heights(height_map(cup), can, upright, xy[:1])[0]
    assert in_cup < 0.02


def test_rest_rotations_lean_every_way():
    rotations = rest_rotations([0.0, 30.0])
    assert len(rotations) == 4 + 8
    ups = rotations[4:, :2, 2]  # the tilted ones' up axes seen from above
    angles = np.degrees(np.arctan2(ups[:, 1], ups[:, 0])) % 360
    assert len(np.unique(np.round(angles))) == 8


def test_lean_pose_slides_until_it_touches(box, cylinder):
    # Tilted 20° towards −x (its top leans to the box), standing on the table at x = 0.25.
    rotation = Rotation.from_euler("y", -20, degrees=True).as_matrix()
    lowest = float((cylinder.mesh.vertices @ rotation[2]).min())
    start = np.array([0.25, 0.0, 0.001 - lowest])
    moved = lean_pose(box, cylinder, rotation, start)
    assert moved is not None and moved[0] < start[0]
    gap = distance(box, Pose(), cylinder, Pose.from_rotation_matrix(rotation, moved))
    assert 0.0 < gap <= LEAN_GAP + 1e-3
    # Leaning away from the box, it never touches.
    away = Rotation.from_euler("y", 20, degrees=True).as_matrix()
    assert lean_pose(box, cylinder, away, start) is None


def test_contacts_of_poses_and_scenes(box, cylinder, cup):
    assert pose_contact(box, cylinder, Pose(np.array([0.0, 0.0, 0.101]))).touches == "reference"
    beside = pose_contact(box, cylinder, Pose(np.array([0.19, 0.0, 0.001])))
    assert beside.touches == "table" and beside.gap == pytest.approx(0.05, abs=2e-3)
    assert pose_contact(box, cylinder, Pose(np.array([0.0, 0.0, 0.15]))).touches == "none"
    can = load_model("builtin:soda_can")
    on_bottom = height_map(cup).at(np.zeros((1, 2)))[0] + 0.001
    assert pose_contact(cup, can, Pose(np.array([0.0, 0.0, on_bottom]))).touches == "reference"
    scene = Scene(
        "s",
        Placement("builtin:box", Pose(np.array([0.3, 0.2, 0.0]))),
        Placement("builtin:cylinder", Pose(np.array([0.3, 0.2, 0.101]))),
    )
    assert scene_contact(scene).touches == "reference"


def test_demo_contacts_keep_the_common_ones_and_the_gaps():
    demos = DemoContacts.of([Contact("table", 0.03)] * 7 + [Contact("both", 0.002)])
    assert demos.touches == {"table"} and demos.gaps == (0.002, 0.03)
    assert demos.matches(Contact("table", 0.03 + GAP_TOLERANCE / 2))
    assert not demos.matches(Contact("table", 0.03 + 2 * GAP_TOLERANCE))  # farther than any
    assert not demos.matches(Contact("reference", 0.0))
    with pytest.raises(InputError):
        DemoContacts.of([])
    with pytest.raises(InputError):
        DemoContacts.of(["table"])


def test_the_result_says_when_no_pose_touches_as_the_demos_did(box, cylinder, euclidean):
    demo_pose = Pose(np.array([0.0, 0.0, 0.101]))
    from teachbot.imitation import describe_poses_of

    demos = describe_poses_of(box, cylinder, [demo_pose])
    options = SearchOptions.placement(grid=COARSE, top=2)
    touching = pose_contact(box, cylinder, demo_pose)
    found = search_pose(
        demos, euclidean, box, cylinder, options, demo_tilts=[0.0], demo_contacts=[touching]
    )
    assert found.poses and found.matched and found.to_json()["matched"] is True
    # Held by nothing: every settled pose rests on something, so none matches.
    floating = Contact("none", 0.05, 1.5)
    others = search_pose(
        demos, euclidean, box, cylinder, options, demo_tilts=[0.0], demo_contacts=[floating]
    )
    assert others.poses and not others.matched and others.to_json()["matched"] is False


def test_placement_puts_the_cylinder_on_the_box_centred(box, cylinder, euclidean):
    demo_pose = Pose(np.array([0.0, 0.0, 0.101]))
    from teachbot.imitation import describe_poses_of

    demos = describe_poses_of(box, cylinder, [demo_pose])
    contact = pose_contact(box, cylinder, demo_pose)
    result = search_pose(
        demos,
        euclidean,
        box,
        cylinder,
        SearchOptions.placement(grid=COARSE, top=2),
        demo_tilts=[0.0],
        demo_contacts=[contact],
    )
    best = result.best
    assert best is not None and result.timings["rest"] > 0
    assert np.allclose(best.pose.translation[:2], 0.0, atol=0.011)
    assert best.pose.translation[2] == pytest.approx(0.10, abs=0.003)
    assert pose_contact(box, cylinder, best.pose).touches == "reference"
    # The estimate counts the rest pass's poses: the search never describes more.
    assert (
        result.evaluated
        <= SearchOptions.placement(grid=COARSE).estimate(box, cylinder, [0.0]).poses
    )
