"""Object models (mesh files, built-ins), sampling, downsampling, poses and collisions."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from teachbot.errors import InputError, ModelLoadError
from teachbot.geometry import (
    ObjectModel,
    Pose,
    box_mesh,
    builtin_names,
    distance,
    in_collision,
    load_model,
    min_height,
    sample_surface,
    voxel_downsample,
    yaw_rotation,
)

FORMATS = ("obj", "stl", "ply", "glb", "dae")
EXTENTS = (0.10, 0.06, 0.04)


# --------------------------------------------------------------------------- loading


@pytest.mark.parametrize("fmt", FORMATS)
def test_mesh_files_load_in_every_format(tmp_path, fmt):
    path = tmp_path / f"box.{fmt}"
    trimesh.creation.box(extents=EXTENTS).export(path)
    model = load_model(path)
    np.testing.assert_allclose(model.extents, EXTENTS, atol=1e-6)
    assert model.mesh.is_watertight
    assert len(model.points) >= 2_000
    # Dense samples lie on the surface of the box.
    half = np.asarray(EXTENTS) / 2
    on_face = np.isclose(np.abs(model.points), half, atol=1e-6).any(axis=1)
    assert np.all(on_face) and np.all(np.abs(model.points) <= half + 1e-6)
    assert load_model(path) is model  # cached


def test_relative_paths_resolve_against_base_dir(tmp_path):
    trimesh.creation.box(extents=EXTENTS).export(tmp_path / "part.stl")
    model = load_model("part.stl", base_dir=tmp_path)
    np.testing.assert_allclose(model.extents, EXTENTS, atol=1e-6)


def test_builtin_models_load_with_plausible_sizes():
    names = builtin_names()
    assert {"box", "cylinder", "open_cup", "bowl", "plate"} <= set(names)
    box = load_model("builtin:box")
    np.testing.assert_allclose(box.extents, [0.20, 0.15, 0.10], atol=1e-9)
    assert box.bounds[0, 2] == pytest.approx(0.0)  # stands on the table
    cylinder = load_model("builtin:cylinder")
    np.testing.assert_allclose(cylinder.extents, [0.08, 0.08, 0.12], atol=1e-3)
    for name in ("open_cup", "bowl", "plate"):
        model = load_model(f"builtin:{name}")
        assert model.name == f"builtin:{name}"
        assert model.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
        assert len(model.downsampled(0.03)) > 5


def test_unknown_builtin_is_a_model_load_error():
    with pytest.raises(ModelLoadError, match="no_such_thing"):
        load_model("builtin:no_such_thing")


def test_missing_file_is_a_model_load_error_naming_the_path(tmp_path):
    path = tmp_path / "absent.obj"
    with pytest.raises(ModelLoadError) as info:
        load_model(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("junk.stl", bytes(range(256)) * 2),
        ("junk.obj", b"hello world\nnot a mesh\n"),
        ("junk.glb", b"\x00\x01garbage" * 20),
        ("junk.dae", b"<xml>garbage"),
        ("junk.ply", b"ply\ngarbage"),
        ("junk.txt", b"1 2 3"),
    ],
)
def test_garbage_file_is_a_model_load_error_naming_the_path(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(ModelLoadError) as info:
        load_model(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, InputError)


# --------------------------------------------------------------------------- clouds


def test_surface_sampling_is_seeded():
    mesh = box_mesh((0.1, 0.1, 0.1))
    a = sample_surface(mesh, 500, seed=1)
    b = sample_surface(mesh, 500, seed=1)
    c = sample_surface(mesh, 500, seed=2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (500, 3)


def test_voxel_downsample_takes_each_voxels_centroid():
    leaf = 0.5
    points = np.array([[0.1, 0.1, 0.1], [0.3, 0.2, 0.1], [1.2, 0.1, 0.1], [-0.2, 0.1, 0.1]])
    got = voxel_downsample(points, leaf)
    expected = np.array([[-0.2, 0.1, 0.1], [0.2, 0.15, 0.1], [1.2, 0.1, 0.1]])  # x fastest
    np.testing.assert_allclose(got, expected, atol=1e-7)
    with pytest.raises(ValueError):
        voxel_downsample(np.zeros((0, 3)), leaf)
    with pytest.raises(ValueError):
        voxel_downsample(points, 0.0)


def test_downsampled_clouds_are_cached_per_leaf():
    model = load_model("builtin:cylinder")
    assert model.downsampled(0.03) is model.downsampled(0.03)
    assert len(model.downsampled(0.01)) > len(model.downsampled(0.03))


# --------------------------------------------------------------------------- poses


@pytest.mark.parametrize(
    ("translation", "rotation"),
    [
        ([np.nan, 0, 0], [1, 0, 0, 0]),
        ([0, np.inf, 0], [1, 0, 0, 0]),
        ([0, 0], [1, 0, 0, 0]),
        ([0, 0, 0], [1, 0, 0, 0.5]),  # norm 1.118
        ([0, 0, 0], [0, 0, 0, 0]),
        ([0, 0, 0], [1, np.nan, 0, 0]),
        ([0, 0, 0], [1, 0, 0]),
    ],
)
def test_invalid_poses_are_rejected(translation, rotation):
    with pytest.raises(InputError):
        Pose(translation, rotation)


def test_near_unit_quaternions_are_normalised():
    pose = Pose([0, 0, 0], [1.0000004, 0, 0, 0])
    assert np.linalg.norm(pose.rotation) == pytest.approx(1.0, abs=1e-15)


def test_pose_apply_compose_inverse():
    rng = np.random.default_rng(0)
    quats = Rotation.random(2, random_state=3).as_quat(scalar_first=True)
    a = Pose(rng.normal(size=3), quats[0])
    b = Pose(rng.normal(size=3), quats[1])
    points = rng.normal(size=(10, 3))
    np.testing.assert_allclose(a.compose(b).apply(points), a.apply(b.apply(points)), atol=1e-12)
    np.testing.assert_allclose(a.inverse().apply(a.apply(points)), points, atol=1e-12)
    assert a.compose(a.inverse()) == Pose.identity()
    np.testing.assert_allclose(a.apply(points), points @ a.rotation_matrix.T + a.translation)
    assert Pose.from_matrix(a.matrix) == a
    restored = Pose(**{k: np.array(v) for k, v in a.to_json().items()})
    assert restored == a
    assert a != b


def test_yaw_reads_the_heading_about_gravity():
    pose = Pose.from_rotation_matrix(yaw_rotation(0.7), [1, 2, 3])
    assert pose.yaw() == pytest.approx(0.7)
    np.testing.assert_allclose(pose.rotation_matrix @ [0, 0, 1], [0, 0, 1], atol=1e-12)


def test_yaw_of_a_pose_lying_at_exactly_90_degrees_is_scipys_without_a_warning():
    import warnings

    lying = Rotation.from_euler("ZYX", [0.7, np.pi / 2, 0.0])
    pose = Pose.from_rotation_matrix(lying.as_matrix(), [0, 0, 0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yaw = pose.yaw()
    with pytest.warns(UserWarning, match="Gimbal lock"):
        expected = pose.scipy_rotation.as_euler("ZYX")[0]
    assert yaw == expected


# --------------------------------------------------------------------------- collisions


@pytest.fixture(scope="module")
def cube() -> ObjectModel:
    return ObjectModel.from_mesh("cube", box_mesh((0.1, 0.1, 0.1)))


def test_boxes_apart_touching_and_overlapping(cube):
    origin = Pose()
    apart = Pose([0.15, 0, 0])
    touching = Pose([0.1, 0, 0])
    overlapping = Pose([0.07, 0.02, 0.01])
    assert not in_collision(cube, origin, cube, apart)
    assert distance(cube, origin, cube, apart) == pytest.approx(0.05, abs=1e-9)
    assert in_collision(cube, origin, cube, touching)  # contact counts as collision
    assert distance(cube, origin, cube, touching) == pytest.approx(0.0, abs=1e-9)
    assert in_collision(cube, origin, cube, overlapping)
    assert distance(cube, origin, cube, overlapping) <= 0.0
    rotated_apart = Pose(
        [0.2, 0, 0], Rotation.from_euler("z", 45, degrees=True).as_quat(scalar_first=True)
    )
    gap = 0.2 - 0.05 - 0.05 * np.sqrt(2)
    assert distance(cube, origin, cube, rotated_apart) == pytest.approx(gap, abs=1e-9)


def test_small_object_inside_an_open_cup_is_not_in_collision():
    cup = load_model("builtin:open_cup")  # radius 4 cm, wall 4 mm, height 10 cm
    small = ObjectModel.from_mesh("small_box", box_mesh((0.02, 0.02, 0.02)))
    inside = Pose([0.0, 0.0, 0.01])
    assert not in_collision(cup, Pose(), small, inside)
    assert distance(cup, Pose(), small, inside) == pytest.approx(0.006, abs=1e-6)  # above the floor
    through_wall = Pose([0.035, 0.0, 0.03])
    assert in_collision(cup, Pose(), small, through_wall)
    assert min_height(small, inside) == pytest.approx(0.01)
