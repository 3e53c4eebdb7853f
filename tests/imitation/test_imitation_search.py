"""Behaviour of `teachbot.imitation.search_pose` on the built-in box and cylinder."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from teachbot.errors import InputError
from teachbot.geometry import (
    ObjectModel,
    Pose,
    box_mesh,
    cylinder_mesh,
    distance,
    load_model,
    open_cup_mesh,
    tilt_degrees,
)
from teachbot.imitation import (
    DEFAULT_GRID,
    TILT_TOLERANCE,
    Grid,
    SearchOptions,
    grid_for,
    is_feasible,
    is_stable,
    loss_of_poses,
    search_pose,
    search_rotations,
    settle_pose,
    tilt_representatives,
    upright_rotations,
)
from tests.imitation.helpers import COARSE, fcl_collide


def test_returns_top_feasible_poses_best_first(box, cylinder, euclidean, on_top_descriptor):
    result = search_pose(
        on_top_descriptor, euclidean, box, cylinder, SearchOptions(grid=COARSE, rotations=4, top=5)
    )
    assert len(result.poses) == 5
    losses = [c.loss for c in result.poses]
    assert losses == sorted(losses)
    assert result.evaluated == 4 * len(COARSE.with_top_level(box, cylinder).translations())
    for candidate in result.poses:
        assert candidate.collision_free
        assert not fcl_collide(box.mesh, Pose(), cylinder.mesh, candidate.pose)
        assert candidate.pose.apply(cylinder.mesh.vertices)[:, 2].min() >= -1e-4


def test_best_pose_of_on_top_demo_is_above_the_box(box, cylinder, euclidean, on_top_descriptor):
    best = search_pose(
        on_top_descriptor, euclidean, box, cylinder, SearchOptions(grid=COARSE, rotations=4)
    ).best
    lowest = best.pose.apply(cylinder.mesh.vertices)[:, 2].min()
    assert lowest >= 0.10 - 1e-6  # resting above the box top, not beside it
    assert abs(best.pose.translation[0]) <= 0.10 and abs(best.pose.translation[1]) <= 0.075


def test_same_seed_same_result_and_seed_changes_rotations(
    box, cylinder, euclidean, on_top_descriptor
):
    kwargs = dict(grid=COARSE, rotations=4, top=3, seed=7)
    a = search_pose(on_top_descriptor, euclidean, box, cylinder, SearchOptions(**kwargs))
    b = search_pose(on_top_descriptor, euclidean, box, cylinder, SearchOptions(**kwargs))
    assert [c.to_json() for c in a.poses] == [c.to_json() for c in b.poses]
    assert np.allclose(search_rotations(4, 7), search_rotations(4, 7))
    assert not np.allclose(search_rotations(4, 7)[2:], search_rotations(4, 8)[2:])
    assert np.allclose(search_rotations(4, 1)[:2], [np.eye(3), [[1, 0, 0], [0, 0, -1], [0, 1, 0]]])


def test_progress_reaches_total_and_never_goes_back(box, cylinder, euclidean, on_top_descriptor):
    calls = []
    lock = threading.Lock()

    def progress(done, total):
        with lock:
            calls.append((done, total))

    result = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=3, chunk=100, workers=2),
        progress=progress,
    )
    total = 3 * len(COARSE.with_top_level(box, cylinder).translations())
    assert calls[-1] == (total, total)
    assert len(calls) > 3
    assert {t for _, t in calls} == {total}
    assert max(d for d, _ in calls) == total == result.evaluated


def test_cancel_stops_early(box, cylinder, euclidean, on_top_descriptor):
    cancel = threading.Event()
    calls = []

    def progress(done, total):
        calls.append(done)
        cancel.set()

    result = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=4, chunk=50, workers=1),
        progress=progress,
        cancel=cancel,
    )
    total = 4 * len(COARSE.with_top_level(box, cylinder).translations())
    assert result.cancelled
    assert result.evaluated == 50 < total
    assert all(np.isfinite(c.loss) for c in result.poses)


def test_refine_never_loses_and_support_keeps_poses_resting(
    box, cylinder, euclidean, on_top_descriptor
):
    plain = search_pose(
        on_top_descriptor, euclidean, box, cylinder, SearchOptions(grid=COARSE, rotations=2, top=3)
    )
    refined = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=2, top=3, refine=True),
    )
    assert refined.best.loss <= plain.best.loss
    assert refined.evaluated > plain.evaluated
    supported = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(
            grid=COARSE, rotations=2, top=3, require_support=True, support_tolerance=0.005
        ),
    )
    for candidate in supported.poses:
        assert is_feasible(
            box, cylinder, candidate.pose, require_support=True, support_tolerance=0.005
        )


def test_floating_pose_fails_support_check(box, cylinder):
    floating = Pose(np.array([0.0, 0.0, 0.16]), np.array([1.0, 0, 0, 0]))
    assert is_feasible(box, cylinder, floating)
    assert not is_feasible(box, cylinder, floating, require_support=True, support_tolerance=0.01)
    resting = Pose(np.array([0.0, 0.0, 0.105]), np.array([1.0, 0, 0, 0]))
    assert is_feasible(box, cylinder, resting, require_support=True, support_tolerance=0.01)


def test_below_table_inside_and_colliding_poses_are_infeasible(box, cylinder):
    assert not is_feasible(box, cylinder, Pose(np.array([0.3, 0.0, -0.01])))
    assert not is_feasible(box, cylinder, Pose(np.array([0.0, 0.0, 0.05])))  # through the box
    from teachbot.geometry import ObjectModel

    big = ObjectModel.from_mesh("big", box_mesh((0.4, 0.4, 0.4)))
    small = ObjectModel.from_mesh("small", box_mesh((0.05, 0.05, 0.05)))
    inside = Pose(np.array([0.0, 0.0, 0.1]))
    assert not fcl_collide(big.mesh, Pose(), small.mesh, inside)  # fcl alone misses it
    assert not is_feasible(big, small, inside)


def test_loss_of_poses_matches_search(box, cylinder, euclidean, on_top_descriptor):
    result = search_pose(
        on_top_descriptor, euclidean, box, cylinder, SearchOptions(grid=COARSE, rotations=3, top=3)
    )
    losses = loss_of_poses(
        on_top_descriptor, euclidean, box, cylinder, [c.pose for c in result.poses]
    )
    assert np.allclose(losses, [c.loss for c in result.poses])


def test_default_grid_has_the_released_code_size_and_grows_with_large_objects(box, cylinder):
    assert DEFAULT_GRID.shape == (21, 21, 11)
    assert len(DEFAULT_GRID.translations()) == 4851
    from teachbot.geometry import ObjectModel

    small = ObjectModel.from_mesh("small", box_mesh((0.1, 0.1, 0.05)))
    assert grid_for(small, small) == DEFAULT_GRID
    grid = grid_for(box, cylinder)  # 0.20 m box + 0.12 m cylinder: x reaches ±0.22
    assert grid.step == DEFAULT_GRID.step and grid.x == pytest.approx((-0.22, 0.22))
    tall = ObjectModel.from_mesh("tall", box_mesh((0.6, 0.4, 0.3)))
    grid = grid_for(tall, cylinder)
    assert grid.x[0] <= -0.3 - 0.12 + 1e-9 and grid.x[1] >= 0.3 + 0.12 - 1e-9
    assert grid.z[1] >= 0.3 + 0.12 - 1e-9  # the top face and above are searched
    assert len(grid.translations()) <= 3 * 4851


def test_the_grid_reaches_as_far_as_the_demos_objects_stood(box, cylinder):
    """A demo 30 cm from its reference: the placement's grid lets the object stand 30 cm
    from the new one; the paper's grid, and demos closer than half the object, change
    nothing; a gap is bounded."""
    from teachbot.imitation.contact import Contact
    from teachbot.imitation.grid import MAX_GAP

    plain = grid_for(box, cylinder)
    assert grid_for(box, cylinder, gap=0.05) == plain  # within the object's own reach
    far = grid_for(box, cylinder, gap=0.30)
    assert far.x[1] >= 0.10 + 0.30 + 0.06 - 1e-9 and far.y[0] <= -(0.075 + 0.30 + 0.06) + 1e-9
    assert far.z == plain.z  # beside the reference, not above it
    assert len(far.translations()) <= 3 * 4851  # the step grew instead
    assert grid_for(box, cylinder, gap=9.0) == grid_for(box, cylinder, gap=MAX_GAP)

    contacts = [Contact("table", 0.30), Contact("table", 0.14)]
    placement = SearchOptions.placement()
    assert placement.search_grid(box, cylinder, contacts).x == far.x
    assert SearchOptions.paper().search_grid(box, cylinder, contacts).x == plain.x
    assert placement.search_grid(box, cylinder).x == plain.x  # no demos' contacts given
    assert (
        placement.estimate(box, cylinder, [0.0, 0.0], contacts).poses
        > placement.estimate(box, cylinder, [0.0, 0.0]).poses
    )


class _BlockMetric:
    name = "lmnn"
    block_sizes = (9, 9, 21)

    def pairwise(self, A, B):
        raise AssertionError("must not be reached")


@pytest.mark.parametrize(
    "change",
    [
        "no demos",
        "wrong length",
        "metric blocks",
        "empty grid",
        "reversed range",
        "top zero",
        "negative upright",
    ],
)
def test_bad_inputs_raise_input_error(box, cylinder, euclidean, on_top_descriptor, change):
    demos, metric, kwargs = on_top_descriptor, euclidean, {"grid": COARSE, "rotations": 1}
    if change == "no demos":
        demos = np.empty((0, 39))
    elif change == "wrong length":
        demos = demos[:, :30]
    elif change == "metric blocks":
        metric = _BlockMetric()
    elif change == "empty grid":
        kwargs["grid"] = np.empty((0, 3))
    elif change == "top zero":
        kwargs["top"] = 0
    elif change == "negative upright":
        kwargs["upright_yaws"] = -1
    with pytest.raises(InputError):
        if change == "reversed range":
            kwargs["grid"] = Grid(z=(0.2, 0.0))
        search_pose(demos, metric, box, cylinder, SearchOptions(**kwargs))


def test_loading_a_missing_model_is_input_error(tmp_path):
    with pytest.raises(InputError):
        load_model(tmp_path / "nope.obj")


def test_settle_drops_onto_the_box_or_the_table(box, cylinder):
    from teachbot.imitation import SETTLE_CLEARANCE, settle_pose

    above_box = settle_pose(box, cylinder, Pose(np.array([0.0, 0.0, 0.115])), max_drop=0.02)
    assert above_box.translation[2] == pytest.approx(0.10 + SETTLE_CLEARANCE, abs=2e-4)
    beside = settle_pose(box, cylinder, Pose(np.array([0.2, 0.0, 0.015])), max_drop=0.02)
    assert beside.translation[2] == pytest.approx(0.0, abs=1e-9)
    assert settle_pose(box, cylinder, Pose(np.array([0.2, 0.0, 0.05])), max_drop=0.02) is None


def test_settle_rejects_an_object_caught_by_its_side_with_its_foot_in_the_air(box, cylinder):
    from teachbot.imitation import foot_rests, settle_pose

    tilt = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6), 0.0, 0.0])  # 60° about x
    # Beside the box, leaning over it: dropped straight down, the cylinder's side meets the
    # box's top edge while its foot is still 7-9 cm above the table.
    for y in (0.12, 0.135, 0.15):
        caught = Pose(np.array([0.0, y, 0.25]), tilt)
        assert settle_pose(box, cylinder, caught, max_drop=0.5) is None, y
    # The same tilt far from the box lands on the table and rests there.
    landed = settle_pose(box, cylinder, Pose(np.array([0.0, 0.4, 0.25]), tilt), max_drop=0.5)
    assert landed is not None and foot_rests(box, cylinder, landed)
    # Standing on the box's top, the foot rests on the reference.
    on_box = settle_pose(box, cylinder, Pose(np.array([0.0, 0.0, 0.115])), max_drop=0.02)
    assert foot_rests(box, cylinder, on_box)
    assert not foot_rests(box, cylinder, Pose(np.array([0.0, 0.0, 0.15])))  # floating


def test_a_face_wider_than_its_support_rests_on_it():
    """A box lying on a pot lid's 3 cm knob: no vertex of its 21 × 15 cm face is near the
    knob, its surface is; it rests there (and stands: its centre is over the knob)."""
    from scipy.spatial.transform import Rotation

    from teachbot.imitation import foot_rests, is_stable, settle_pose

    lid, box = load_model("builtin:pot_lid"), load_model("builtin:cracker_box")
    lying = Rotation.from_euler("x", 90, degrees=True).as_quat()[[3, 0, 1, 2]]
    centre = Pose(np.zeros(3), lying).apply(box.mesh.center_mass[None])[0]
    above = Pose(np.array([-centre[0], -centre[1], 0.12]), lying)
    settled = settle_pose(lid, box, above, max_drop=0.05)
    assert settled is not None
    low = settled.apply(box.mesh.vertices)[:, 2].min()
    assert low == pytest.approx(lid.bounds[1, 2], abs=0.003)  # on the knob, not the brim
    assert foot_rests(lid, box, settled) and is_stable(lid, box, settled)
    # A centimetre above the knob it does not rest.
    lifted = Pose(settled.translation + np.array([0.0, 0.0, 0.01]), lying)
    assert not foot_rests(lid, box, lifted)


def test_support_search_returns_resting_poses(box, cylinder, euclidean, on_top_descriptor):
    result = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=4, top=3, require_support=True),
    )
    assert result.poses
    for candidate in result.poses:
        assert not fcl_collide(box.mesh, Pose(), cylinder.mesh, candidate.pose)
        lowest = candidate.pose.apply(cylinder.mesh.vertices)[:, 2].min()
        on_table = abs(lowest) < 1e-6
        from teachbot.geometry import distance

        assert on_table or distance(box, Pose(), cylinder, candidate.pose) < 0.002
    losses = loss_of_poses(
        on_top_descriptor, euclidean, box, cylinder, [c.pose for c in result.poses]
    )
    assert np.allclose(losses, [c.loss for c in result.poses])


def test_stability_rejects_a_cylinder_balanced_on_its_rim(box, cylinder):
    from teachbot.imitation import is_stable, settle_pose

    upright = settle_pose(box, cylinder, Pose(np.array([0.25, 0.0, 0.01])), max_drop=0.02)
    assert is_stable(box, cylinder, upright)
    tilt = np.array([np.cos(np.pi / 8), np.sin(np.pi / 8), 0.0, 0.0])  # 45° about x
    lowest = Pose(np.zeros(3), tilt).apply(cylinder.mesh.vertices)[:, 2].min()
    on_rim = Pose(np.array([0.3, 0.0, -lowest + 0.001]), tilt)
    settled = settle_pose(box, cylinder, on_rim, max_drop=0.02)
    assert settled is not None  # it rests on the table …
    assert not is_stable(box, cylinder, settled)  # … but would tip over
    assert is_feasible(box, cylinder, on_rim, require_support=True)
    assert not is_feasible(box, cylinder, on_rim, require_support=True, require_stable=True)


def test_upright_rotations_stand_or_lie_and_turn_about_gravity():
    rotations = upright_rotations(4)
    assert rotations.shape == (8, 3, 3)
    assert np.allclose(rotations @ rotations.transpose(0, 2, 1), np.eye(3), atol=1e-12)
    # standing: the object's z axis stays vertical; lying: it becomes horizontal
    assert np.allclose(rotations[:4, :, 2], [0.0, 0.0, 1.0])
    assert np.allclose(rotations[4:, 2, 2], 0.0)
    assert np.allclose(rotations[0], np.eye(3))


def test_upright_pass_adds_finer_poses_and_never_loses(box, cylinder, euclidean, on_top_descriptor):
    calls = []
    lock = threading.Lock()

    def progress(done, total):
        with lock:
            calls.append((done, total))

    plain = search_pose(
        on_top_descriptor, euclidean, box, cylinder, SearchOptions(grid=COARSE, rotations=2)
    )
    upright = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=2, upright_yaws=2),
        progress=progress,
    )
    fine = COARSE.with_top_level(box, cylinder).halved().translations()
    total = 2 * len(COARSE.with_top_level(box, cylinder).translations()) + 4 * len(fine)
    assert upright.evaluated == total
    assert calls[-1] == (total, total)
    assert upright.best.loss <= plain.best.loss
    for candidate in upright.poses:
        assert not fcl_collide(box.mesh, Pose(), cylinder.mesh, candidate.pose)


def test_grid_axes_run_through_the_reference_origin():
    axis = Grid(step=0.03).axis((-0.20, 0.20))
    assert np.isclose(axis, 0.0).any()  # straight above the reference's centre
    assert axis.min() >= -0.20 and axis.max() <= 0.20 and np.allclose(np.diff(axis), 0.03)
    assert np.allclose(DEFAULT_GRID.axis(DEFAULT_GRID.x), np.linspace(-0.20, 0.20, 21))
    assert DEFAULT_GRID.shape == (21, 21, 11)
    assert np.allclose(Grid().axis((0.05, 0.12)), [0.05, 0.07, 0.09, 0.11])  # no 0: from lo


def test_tilt_degrees_stand_lie_and_upside_down():
    assert np.allclose(
        tilt_degrees(upright_rotations(3, (0.0, 90.0, 180.0))), [0.0] * 3 + [90.0] * 3 + [180.0] * 3
    )
    assert float(tilt_degrees(np.eye(3))) == 0.0


def test_tilt_representatives_cover_every_demo_tilt():
    demos = np.array([13.0, 18.0, 25.0, 40.0, 41.0, 72.0])
    covered = [0.0, 31.4]
    chosen = covered + tilt_representatives(demos, covered)
    assert all(min(abs(t - c) for c in chosen) <= TILT_TOLERANCE for t in demos)
    assert tilt_representatives(np.array([1.0, 2.0]), [0.0]) == []


def test_demo_tilts_keep_only_poses_tilted_like_a_demo(box, cylinder, euclidean, on_top_descriptor):
    # Of four rotations (tilts 0°, 90°, 31°, 44°) none is upside down: one replaces them.
    result = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=4, match_tilt=True),
        demo_tilts=[180.0],
    )
    assert result.evaluated == len(COARSE.with_top_level(box, cylinder).translations())
    assert len(result.poses) == 5
    for candidate in result.poses:
        assert tilt_degrees(candidate.pose.rotation_matrix) >= 180.0 - TILT_TOLERANCE
        assert not fcl_collide(box.mesh, Pose(), cylinder.mesh, candidate.pose)
    standing = search_pose(
        on_top_descriptor,
        euclidean,
        box,
        cylinder,
        SearchOptions(grid=COARSE, rotations=4, match_tilt=True),
        demo_tilts=[2.0],
    )
    # the identity alone
    assert standing.evaluated == len(COARSE.with_top_level(box, cylinder).translations())
    assert all(tilt_degrees(c.pose.rotation_matrix) <= 12.0 for c in standing.poses)


@pytest.mark.parametrize(
    "tilts, tolerance, message",
    [
        ([200.0], 10.0, "within"),
        ([np.nan], 10.0, "finite"),
        ([0.0, 0.0], 10.0, "2 demo tilts"),
        ([], 10.0, "at least one"),
        ([0.0], -1.0, "tilt_tolerance"),
    ],
)
def test_bad_demo_tilts_raise(
    box, cylinder, euclidean, on_top_descriptor, tilts, tolerance, message
):
    with pytest.raises(InputError, match=message):
        search_pose(
            on_top_descriptor,
            euclidean,
            box,
            cylinder,
            SearchOptions(grid=COARSE, rotations=2, tilt_tolerance=tolerance, match_tilt=True),
            demo_tilts=tilts,
        )


def _tilted_about_y(angle_degrees: float, foot: np.ndarray, radius: float) -> Pose:
    """A cylinder tilted about y (its top toward −x), the low edge of its base at ``foot``."""
    half = np.radians(angle_degrees) / 2
    pose = Pose(np.zeros(3), np.array([np.cos(half), 0.0, -np.sin(half), 0.0]))
    base_edge = pose.apply(np.array([[-radius, 0.0, 0.0]]))[0]
    return Pose(foot - base_edge, pose.rotation)


def test_stability_sees_a_stick_leaning_in_a_cup_and_a_lid_tipping_off_its_edge():
    cup = ObjectModel.from_mesh("cup", open_cup_mesh(0.04, 0.10))
    stick = ObjectModel.from_mesh("stick", cylinder_mesh(0.005, 0.16))
    # Foot 2 mm above the cup's floor: lean it over until it comes within 1.5 mm of the rim.
    foot = np.array([0.025, 0.0, 0.004 + 0.002])
    low, high = 5.0, 60.0
    for _ in range(30):
        middle = (low + high) / 2
        if distance(cup, Pose(), stick, _tilted_about_y(middle, foot, 0.005)) > 0.0015:
            low = middle
        else:
            high = middle
    leaning = _tilted_about_y(low, foot, 0.005)
    assert 20.0 < low < 50.0
    assert is_stable(cup, stick, leaning)  # foot on the cup's floor, side on its rim
    alone = Pose(leaning.translation + np.array([0.5, 0.0, -0.004]), leaning.rotation)
    assert not is_stable(cup, stick, alone)  # the same tilt on the table, touching nothing
    lid = ObjectModel.from_mesh("lid", box_mesh([0.16, 0.12, 0.008]))
    half = np.radians(70.0) / 2
    on_edge = np.array([np.cos(half), np.sin(half), 0.0, 0.0])  # 70° about x: on one edge
    standing = settle_pose(cup, lid, Pose(np.array([0.4, 0.0, 0.07]), on_edge), max_drop=0.02)
    assert standing is not None and not is_stable(cup, lid, standing)
    flat = settle_pose(cup, lid, Pose(np.array([0.4, 0.0, 0.01])), max_drop=0.02)
    assert flat is not None and is_stable(cup, lid, flat)


@pytest.mark.parametrize("past_the_edge, stays", [(-0.003, True), (0.003, False)])
def test_stability_ends_support_at_the_reference_edge(box, cylinder, past_the_edge, stays):
    # The cylinder stands on the box with its axis 3 mm inside / outside the box's +x edge.
    x = box.bounds[1, 0] + past_the_edge
    resting = settle_pose(box, cylinder, Pose(np.array([x, 0.0, box.bounds[1, 2] + 0.005])), 0.02)
    assert resting is not None
    assert is_stable(box, cylinder, resting) is stays


def test_stability_of_a_drawer_lying_on_a_board_takes_milliseconds():
    """Its few dozen contacts lie along a thin strip: a Delaunay triangulation of them took
    qhull 0.17–0.55 s of CPU (a cancel waited for it); the support's hull takes ~1 ms."""
    import time

    from teachbot.imitation import is_stable, settle_pose, support_points

    board, drawer = load_model("builtin:cutting_board"), load_model("builtin:drawer")
    on_its_side = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])  # 90° about x
    resting = settle_pose(board, drawer, Pose(np.array([0.1, 0.1, 0.3]), on_its_side), 0.5)
    assert resting is not None and len(support_points(board, drawer, resting)) >= 20
    began = time.thread_time()
    stable = is_stable(board, drawer, resting)
    assert time.thread_time() - began < 0.05
    # The same answer as the triangulation's (the slow way, once).
    from scipy.spatial import Delaunay

    from teachbot.imitation.physics import _centre_of_mass

    contacts = support_points(board, drawer, resting)[:, :2]
    centre = resting.apply(_centre_of_mass(drawer)[None])[0, :2]
    assert stable == bool(Delaunay(contacts).find_simplex(centre) >= 0)
