"""Properties of the descriptor: invariances, normalisation, presets, undefined pairs, errors,
and the compiled kernel against the plain numpy path and a brute-force oracle."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teachbot.descriptor import (
    DEFAULT_PRESET,
    PRESETS,
    Preset,
    _describe_poses_numpy,
    custom_preset,
    describe,
    describe_poses,
    get_preset,
)
from teachbot.footprint import footprint_frame

IROS = get_preset("iros2017")
PAPER = get_preset("paper-text")
ORIENTED = get_preset("iros2017-oriented")
EXTENDED = get_preset("iros2017-extended")


def brute_force(reference: np.ndarray, obj: np.ndarray, preset: Preset) -> np.ndarray:
    """The descriptor pair by pair, straight from the definition (arccos, cross products,
    a sort for the nearest distances): an oracle independent of the library's tricks."""
    ref = np.asarray(reference, dtype=np.float64)
    obj = np.asarray(obj, dtype=np.float64)
    centroid = ref.astype(np.float32).mean(axis=0, dtype=np.float32).astype(np.float64)
    g = np.array([0.0, 0.0, -1.0])
    width = np.pi / preset.angle_bins
    h_theta = np.zeros(preset.angle_bins)
    h_phi = np.zeros(preset.angle_bins)
    distances = []
    for p in ref:
        r = p - centroid
        n1 = np.cross(r, g)
        for q in obj:
            d = q - p
            distances.append(np.float32(np.linalg.norm(d)))
            if np.linalg.norm(r) > 0 and np.linalg.norm(d) > 0:
                cos = r @ d / (np.linalg.norm(r) * np.linalg.norm(d))
                h_theta[
                    min(int(np.arccos(np.clip(cos, -1, 1)) / width), preset.angle_bins - 1)
                ] += 1
            n2 = np.cross(d, r) if preset.n2_is_d_cross_r else np.cross(r, d)
            rr, dd = r @ r, d @ d
            if n1 @ n1 > 1e-12 * rr and n2 @ n2 > 1e-12 * rr * dd:
                cos = n1 @ n2 / (np.linalg.norm(n1) * np.linalg.norm(n2))
                h_phi[min(int(np.arccos(np.clip(cos, -1, 1)) / width), preset.angle_bins - 1)] += 1
    k = preset.nearest_count(len(distances))
    nearest = np.sort(np.array(distances, dtype=np.float64))[:k]
    edges = np.array([-np.inf, *preset.distance_edges, np.inf])
    h_d = np.array([np.sum((nearest > lo) & (nearest <= hi)) for lo, hi in pairwise(edges)])
    blocks = [h_theta / max(h_theta.sum(), 1), h_phi / max(h_phi.sum(), 1), h_d / float(k)]
    if preset.orientation:
        h_o = np.zeros(preset.angle_bins)
        for offset in obj - obj.mean(axis=0):
            if np.linalg.norm(offset) > 0:
                cos = offset @ g / np.linalg.norm(offset)
                h_o[min(int(np.arccos(np.clip(cos, -1, 1)) / width), preset.angle_bins - 1)] += 1
        blocks.append(h_o / max(h_o.sum(), 1))
    if preset.footprint:  # the rectangle from the library, each point classified by hand
        frame = footprint_frame(ref)
        h_c = np.zeros(3)
        for q in obj:
            along = frame.axes @ q[:2]
            limits = zip(along, frame.low, frame.high, strict=True)
            beyond = sum(a < lo or a > hi for a, lo, hi in limits)
            h_c[beyond if frame.has_corners else min(beyond, 1)] += 1
        blocks.append(h_c / len(obj))
    return np.concatenate(blocks)


def random_cloud(rng: np.random.Generator, count: int, centre, spread: float) -> np.ndarray:
    return rng.normal(size=(count, 3)) * spread + np.asarray(centre)


def block_tolerance(preset: Preset, n: int, m: int, pairs: float) -> np.ndarray:
    """Per-value tolerance worth `pairs` pairs crossing a bin edge (angles), one for h_d."""
    tol = np.full(preset.size, pairs / (n * m))
    tol[preset.blocks["distance"]] = 1.0 / preset.nearest_count(n * m) + 1e-12
    return tol


def assert_close_per_value(a: np.ndarray, b: np.ndarray, tol: np.ndarray) -> None:
    excess = np.abs(a - b) - tol
    assert np.all(excess <= 0), f"differences {np.abs(a - b)} exceed {tol}"


# --------------------------------------------------------------------------- presets


def test_presets_have_the_documented_shapes():
    assert DEFAULT_PRESET == "iros2017"
    assert IROS.size == 39 and IROS.block_sizes == (18, 18, 3)
    assert PAPER.size == 39 and PAPER.block_sizes == (9, 9, 21)
    assert IROS.n2_is_d_cross_r and not PAPER.n2_is_d_cross_r
    assert ORIENTED.size == 57 and ORIENTED.block_sizes == (18, 18, 3, 18)
    assert list(ORIENTED.blocks) == ["theta", "phi", "distance", "orientation"]
    assert EXTENDED.size == 60 and EXTENDED.block_sizes == (18, 18, 3, 18, 3)
    assert list(EXTENDED.blocks)[-1] == "footprint"
    # the authors' presets keep the JSON their stored descriptors are keyed by
    assert "orientation" not in IROS.to_json() and "orientation" not in PAPER.to_json()
    for preset in PRESETS.values():
        blocks = preset.blocks
        assert [b.stop - b.start for b in blocks.values()] == list(preset.block_sizes)
        assert Preset.from_json(preset.to_json()) == preset
    assert np.allclose(np.arccos(IROS.cosine_edges), np.arange(1, 18) * np.pi / 18)


def test_invalid_presets_are_rejected():
    with pytest.raises(ValueError, match="unknown descriptor preset"):
        get_preset("nope")
    with pytest.raises(ValueError):
        custom_preset(angle_bins=0)
    with pytest.raises(ValueError):
        custom_preset(distance_edges=(0.2, 0.1))
    with pytest.raises(ValueError):
        custom_preset(nearest_fraction=0.0)


# --------------------------------------------------------------------------- oracle


@pytest.mark.parametrize(
    "preset",
    [
        IROS,
        PAPER,
        ORIENTED,
        EXTENDED,
        custom_preset(angle_bins=7, distance_edges=(0.05,)),
        custom_preset(footprint=True),
        custom_preset(PAPER, orientation=True),
    ],
)
def test_describe_and_kernel_match_a_brute_force_oracle(preset):
    rng = np.random.default_rng(3)
    ref = random_cloud(rng, 25, [0, 0, 0.05], 0.05)
    obj = random_cloud(rng, 15, [0, 0, 0], 0.03)
    rotations = Rotation.random(3, random_state=4).as_matrix()
    translations = rng.uniform(-0.1, 0.15, (3, 3))
    fast = describe_poses(ref, obj, rotations, translations, preset)
    for rot, t, row in zip(rotations, translations, fast, strict=True):
        moved = obj @ rot.T + t
        expected = brute_force(ref, moved, preset)
        np.testing.assert_allclose(describe(ref, moved, preset), expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(row, expected, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- kernel


@pytest.mark.parametrize("preset", [IROS, PAPER, ORIENTED, EXTENDED])
def test_kernel_bins_every_pair_as_the_numpy_path(coarse, preset):
    """Random poses of the 3 cm reference clouds: identical descriptors.

    Both compute in float64 from the same formulas up to the order of operations, so only a
    pair within ~1e-16 of an edge could land differently; none does here.
    """
    rng = np.random.default_rng(0)
    count = 300
    rotations = Rotation.random(count, random_state=1).as_matrix()
    translations = rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.2], (count, 3))
    fast = describe_poses(coarse.box, coarse.cylinder, rotations, translations, preset)
    plain = _describe_poses_numpy(
        coarse.box, coarse.cylinder, rotations, translations, preset, max_pairs_per_batch=500_000
    )
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-12)


def test_kernel_matches_numpy_at_1cm_leaf(fine):
    rotations = Rotation.random(3, random_state=7).as_matrix()
    translations = np.array([[0.0, 0.0, 0.16], [0.13, 0.02, 0.05], [-0.05, 0.1, 0.2]])
    fast = describe_poses(fine.box, fine.cylinder, rotations, translations)
    plain = _describe_poses_numpy(fine.box, fine.cylinder, rotations, translations)
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-12)


def test_quaternions_and_matrices_give_the_same_descriptors(coarse):
    quats = Rotation.random(5, random_state=2).as_quat(scalar_first=True)
    translations = np.tile([0.0, 0.05, 0.15], (5, 1))
    matrices = Rotation.from_quat(quats, scalar_first=True).as_matrix()
    a = describe_poses(coarse.box, coarse.cylinder, quats, translations)
    b = describe_poses(coarse.box, coarse.cylinder, matrices, translations)
    np.testing.assert_array_equal(a, b)


def test_h_o_of_rotations_repeated_over_a_grid_is_each_pose_s_own(coarse):
    """h_o is binned once per distinct rotation: a grid's repeated rotations, interleaved,
    still give every pose the histogram of its own rotation."""
    rotations = Rotation.random(3, random_state=9).as_matrix()[[0, 1, 0, 2, 1, 0, 2, 2]]
    translations = np.random.default_rng(9).uniform(-0.15, 0.15, (8, 3))
    batched = describe_poses(coarse.box, coarse.cylinder, rotations, translations, ORIENTED)
    for rot, t, row in zip(rotations, translations, batched, strict=True):
        single = describe(coarse.box, coarse.cylinder @ rot.T + t, ORIENTED)
        np.testing.assert_allclose(row, single, rtol=0, atol=1e-12)


def test_batched_path_equals_single_scene_path(coarse):
    rng = np.random.default_rng(5)
    rotations = Rotation.random(6, random_state=6).as_matrix()
    translations = rng.uniform(-0.15, 0.15, (6, 3))
    batched = describe_poses(coarse.box, coarse.cylinder, rotations, translations)
    assert batched.shape == (6, 39)
    for rot, t, row in zip(rotations, translations, batched, strict=True):
        single = describe(coarse.box, coarse.cylinder @ rot.T + t)
        np.testing.assert_allclose(row, single, rtol=0, atol=1e-12)
    # A batch limit smaller than one pose still works and changes nothing.
    small = _describe_poses_numpy(
        coarse.box, coarse.cylinder, rotations, translations, max_pairs_per_batch=10
    )
    np.testing.assert_allclose(small, batched, rtol=0, atol=1e-12)


def test_concurrent_callers_get_the_serial_results(coarse):
    """The pose search may call describe_poses from worker threads."""
    from concurrent.futures import ThreadPoolExecutor

    rotations = Rotation.random(4, random_state=11).as_matrix()
    jobs = [np.random.default_rng(i).uniform(-0.15, 0.15, (50, 3)) for i in range(4)]
    serial = [
        describe_poses(coarse.box, coarse.cylinder, rotations[[i] * 50], jobs[i]) for i in range(4)
    ]
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = list(
            pool.map(
                lambda i: describe_poses(coarse.box, coarse.cylinder, rotations[[i] * 50], jobs[i]),
                range(4),
            )
        )
    for a, b in zip(serial, parallel, strict=True):
        np.testing.assert_array_equal(a, b)


def test_kernel_batches_join_seamlessly(coarse, monkeypatch):
    import teachbot.descriptor as descriptor

    rotations = Rotation.random(23, random_state=12).as_matrix()
    translations = np.random.default_rng(12).uniform(-0.15, 0.15, (23, 3))
    whole = describe_poses(coarse.box, coarse.cylinder, rotations, translations)
    monkeypatch.setattr(descriptor, "_KERNEL_BATCH_POSES", 5)
    pieces = describe_poses(coarse.box, coarse.cylinder, rotations, translations)
    np.testing.assert_array_equal(pieces, whole)


@pytest.mark.parametrize("edge", [0.06, 0.20, 0.42, 1.2])
def test_squared_distance_thresholds_bin_as_float32_distances(edge):
    """The kernel compares |d|² with T; the authors' code compares float32(|d|) with the edge."""
    from teachbot.descriptor import _squared_distance_threshold

    threshold = _squared_distance_threshold(edge)

    def as_float32_distance(squared: float) -> float:
        return float(np.float32(np.sqrt(squared)))

    assert as_float32_distance(threshold) <= edge
    assert as_float32_distance(np.nextafter(threshold, np.inf)) > edge
    assert threshold == pytest.approx(edge**2, rel=1e-6)


def test_no_poses_give_an_empty_array(coarse):
    out = describe_poses(coarse.box, coarse.cylinder, np.zeros((0, 3, 3)), np.zeros((0, 3)))
    assert out.shape == (0, 39)


# --------------------------------------------------------------------------- properties


def test_each_histogram_sums_to_one(coarse, fine):
    rotations = Rotation.random(20, random_state=8).as_matrix()
    translations = np.random.default_rng(8).uniform(-0.3, 0.3, (20, 3))
    for ref in (coarse, fine):
        for preset in (IROS, PAPER, ORIENTED, EXTENDED):
            out = describe_poses(ref.box, ref.cylinder, rotations[:4], translations[:4], preset)
            for block in preset.blocks.values():
                np.testing.assert_allclose(out[:, block].sum(axis=1), 1.0, atol=1e-12)
            assert np.all(out >= 0)


@pytest.mark.parametrize("pose", ["pose1_beside_x", "pose3_tilted_above"])
def test_translating_and_yawing_the_scene_leave_the_descriptor_unchanged(coarse, pose):
    """Up to a pair that rounding (float32 centroid) moves across a bin edge."""
    box, cyl = coarse.box.astype(np.float64), coarse.moved[pose].astype(np.float64)
    base = describe(box, cyl)
    tol = block_tolerance(IROS, len(box), len(cyl), pairs=2)
    shift = np.array([0.31, -0.22, 0.05])
    assert_close_per_value(describe(box + shift, cyl + shift), base, tol)
    for angle in (0.4, 1.9, -2.6):
        yaw = Rotation.from_euler("z", angle).as_matrix()
        moved = describe((box @ yaw.T) + shift, (cyl @ yaw.T) + shift)
        assert_close_per_value(moved, base, tol)


def test_tilting_the_scene_changes_h_phi_only(coarse):
    """θ and |d| ignore gravity, φ does not: a rotation about a horizontal axis moves h_φ."""
    box, cyl = coarse.box.astype(np.float64), coarse.moved["pose0_on_top"].astype(np.float64)
    base = describe(box, cyl)
    tol = block_tolerance(IROS, len(box), len(cyl), pairs=2)
    blocks = IROS.blocks
    for axis in ("x", "y"):
        tilt = Rotation.from_euler(axis, 90, degrees=True).as_matrix()
        tilted = describe(box @ tilt.T, cyl @ tilt.T)
        for name in ("theta", "distance"):
            sl = blocks[name]
            assert_close_per_value(tilted[sl], base[sl], tol[sl])
        assert np.abs(tilted[blocks["phi"]] - base[blocks["phi"]]).sum() > 0.2


def test_h_o_says_how_the_object_is_turned_and_nothing_else(coarse):
    """h_o follows the object's own rotation against gravity: not where it stands, not its
    yaw, not the reference; upright, upside down and lying differ."""
    box, cup = coarse.box.astype(np.float64), random_cloud(np.random.default_rng(5), 40, 0, 1)
    cup = cup * [0.03, 0.03, 0.05]
    cup = cup[cup[:, 2] < 0.02]  # open at the top: more of it below its centroid
    orientation = ORIENTED.blocks["orientation"]

    def h_o(rotation, shift=(0.0, 0.0, 0.2), reference=box):
        moved = cup @ rotation.T + np.asarray(shift)
        full = describe(reference, moved, ORIENTED)
        np.testing.assert_array_equal(full[:39], describe(reference, moved, IROS))
        return full[orientation]

    upright = h_o(np.eye(3))
    yaw = Rotation.from_euler("z", 1.1).as_matrix()
    np.testing.assert_allclose(h_o(yaw, (0.3, -0.1, 0.0)), upright, atol=1e-12)
    np.testing.assert_allclose(h_o(np.eye(3), reference=box * 2.0 + 1.0), upright, atol=1e-12)
    upside_down = h_o(Rotation.from_euler("x", 180, degrees=True).as_matrix())
    lying = h_o(Rotation.from_euler("x", 90, degrees=True).as_matrix())
    np.testing.assert_allclose(upside_down, upright[::-1], atol=1e-12)  # θ → 180° − θ
    assert np.abs(upside_down - upright).sum() > 0.2
    assert np.abs(lying - upright).sum() > 0.2 and np.abs(lying - upside_down).sum() > 0.2


def _box_top(size=(0.30, 0.20), height=0.1, yaw=0.0, shift=(0.0, 0.0)) -> np.ndarray:
    """Points on a box's top face and sides (a reference), turned by ``yaw``."""
    x, y = np.meshgrid(np.linspace(-0.5, 0.5, 16) * size[0], np.linspace(-0.5, 0.5, 11) * size[1])
    top = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, height)])
    sides = top * [1, 1, 0]
    turn = Rotation.from_euler("z", yaw).as_matrix()
    return np.vstack([top, sides]) @ turn.T + [*shift, 0.0]


def test_h_c_tells_inside_from_beside_a_side_from_beside_a_corner():
    """The footprint's frame turns with the reference; a round one has no corners."""
    cup = random_cloud(np.random.default_rng(6), 30, 0, 0.015)
    footprint = EXTENDED.blocks["footprint"]

    def h_c(reference, where, yaw=0.0, shift=(0.0, 0.0)):
        turn = Rotation.from_euler("z", yaw).as_matrix()
        place = turn @ np.array([*where, 0.13]) + [*shift, 0.0]
        return describe(reference, cup @ turn.T + place, EXTENDED)[footprint]

    box = _box_top()
    np.testing.assert_allclose(h_c(box, (0.0, 0.0)), [1, 0, 0])
    side, corner = h_c(box, (0.15, 0.0)), h_c(box, (0.15, 0.10))
    assert side[1] > 0.3 and side[2] == 0  # over the middle of the short side
    assert corner[2] > 0.1 and corner[0] > 0.1  # over a corner
    turned = _box_top(yaw=0.7, shift=(0.4, -0.2))
    for where in ((0.0, 0.0), (0.15, 0.0), (0.15, 0.10)):
        np.testing.assert_allclose(h_c(turned, where, 0.7, (0.4, -0.2)), h_c(box, where))
    assert footprint_frame(box).has_corners and footprint_frame(_box_top((0.2, 0.2))).has_corners
    angle = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    disc = np.column_stack([0.1 * np.cos(angle), 0.1 * np.sin(angle), np.full(60, 0.1)])
    assert not footprint_frame(disc).has_corners
    for where in ((0.1, 0.0), (0.08, 0.08), (0.2, 0.2)):
        assert h_c(disc, where)[2] == 0
    # a reference that is a line seen from above (a pole): no area, no corners, no error
    pole = np.column_stack([np.zeros(10), np.linspace(0, 0.2, 10), np.linspace(0, 0.3, 10)])
    assert not footprint_frame(pole).has_corners
    assert h_c(pole, (0.0, 0.1)).sum() == pytest.approx(1.0)


def test_paper_text_mirrors_h_phi_against_the_authors_code(coarse):
    """n2 = r × d flips the sign of cos φ: bin b becomes bin B−1−b."""
    box, cyl = coarse.box, coarse.moved["pose3_tilted_above"]
    for base in (IROS, PAPER):
        d_cross_r = describe(box, cyl, custom_preset(base, n2_is_d_cross_r=True))
        r_cross_d = describe(box, cyl, custom_preset(base, n2_is_d_cross_r=False))
        phi = base.blocks["phi"]
        assert not np.allclose(d_cross_r[phi], d_cross_r[phi][::-1])  # not symmetric itself
        np.testing.assert_allclose(r_cross_d[phi], d_cross_r[phi][::-1], atol=1e-12)
        for other in ("theta", "distance"):
            sl = base.blocks[other]
            np.testing.assert_array_equal(r_cross_d[sl], d_cross_r[sl])


def _symmetric_reference(extra_point) -> np.ndarray:
    """Points whose float32 mean is exactly the origin, plus one point there or on the z axis."""
    ring = np.array(
        [[0.0625, 0.0, 0.03125], [-0.0625, 0.0, -0.03125], [0.0, 0.125, 0.0], [0.0, -0.125, 0.0]]
    )
    return np.vstack([ring, ring * 0.5, [extra_point], [-np.asarray(extra_point)]])


@pytest.mark.parametrize("implementation", ["describe", "describe_poses"])
def test_pairs_with_undefined_angles_are_left_out(implementation):
    rng = np.random.default_rng(9)
    obj = random_cloud(rng, 7, [0.05, 0.02, 0.2], 0.02)

    def run(ref):
        if implementation == "describe":
            return describe(ref, obj)
        return describe_poses(ref, obj, np.eye(3)[None], np.zeros((1, 3)))[0]

    # A reference point at the centroid: r = 0, so θ and φ are undefined for its pairs.
    at_centroid = _symmetric_reference([0.0, 0.0, 0.0])
    out = run(at_centroid)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, brute_force(at_centroid, obj, IROS), atol=1e-12)
    defined_pairs = (len(at_centroid) - 2) * len(obj)  # both (0, 0, 0) points
    theta_counts = out[IROS.blocks["theta"]] * defined_pairs
    np.testing.assert_allclose(theta_counts, np.round(theta_counts), atol=1e-9)
    assert theta_counts.sum() == pytest.approx(defined_pairs)
    # Reference points straight above / below the centroid: r ∥ g, φ undefined, θ defined.
    on_axis = _symmetric_reference([0.0, 0.0, 0.0625])
    out = run(on_axis)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, brute_force(on_axis, obj, IROS), atol=1e-12)
    phi_counts = out[IROS.blocks["phi"]] * (len(on_axis) - 2) * len(obj)
    np.testing.assert_allclose(phi_counts, np.round(phi_counts), atol=1e-9)
    theta_counts = out[IROS.blocks["theta"]] * len(on_axis) * len(obj)
    np.testing.assert_allclose(theta_counts, np.round(theta_counts), atol=1e-9)


def test_coincident_points_leave_their_pair_out_of_the_angles():
    ref = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.05]])
    obj = np.array([[0.1, 0.0, 0.0], [0.2, 0.1, 0.3]])  # the first equals a reference point
    out = describe(ref, obj)
    np.testing.assert_allclose(out, brute_force(ref, obj, IROS), atol=1e-12)
    assert np.all(np.isfinite(out))


# --------------------------------------------------------------------------- bad input


GOOD = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
BAD_CLOUDS = {
    "empty": np.zeros((0, 3)),
    "single point": np.zeros((1, 3)),
    "nan": np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]),
    "inf": np.array([[0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]]),
    "wrong shape": np.zeros((4, 2)),
}


@pytest.mark.parametrize("name", BAD_CLOUDS)
def test_bad_clouds_raise_value_error(name):
    bad = BAD_CLOUDS[name]
    with pytest.raises(ValueError, match="reference_points"):
        describe(bad, GOOD)
    with pytest.raises(ValueError, match="object_points"):
        describe(GOOD, bad)
    with pytest.raises(ValueError, match="object_points"):
        describe_poses(GOOD, bad, np.eye(3)[None], np.zeros((1, 3)))


def test_bad_poses_raise_value_error():
    with pytest.raises(ValueError, match="translations"):
        describe_poses(GOOD, GOOD, np.eye(3)[None], np.array([[np.nan, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="rotations"):
        describe_poses(GOOD, GOOD, np.eye(3)[None].repeat(2, 0), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="rotations"):
        describe_poses(GOOD, GOOD, np.full((1, 3, 3), np.inf), np.zeros((1, 3)))
