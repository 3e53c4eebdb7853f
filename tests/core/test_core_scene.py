"""Scene files (``teachbot-scene/1``): round trip, validation, derived frames, examples."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from teachbot.errors import SceneFormatError
from teachbot.geometry import Pose, in_collision, yaw_rotation
from teachbot.scene import FORMAT, Placement, Scene, load_scene, save_scene, scene_from_json

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
QUARTER_YAW = [0.9238795325112867, 0.0, 0.0, 0.3826834323650898]  # 45° about z


def scene_data(**changes) -> dict:
    data = {
        "format": FORMAT,
        "name": "cylinder_on_box",
        "relation": "on top",
        "reference": {"model": "builtin:box", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0]},
        "object": {
            "model": "builtin:cylinder",
            "translation": [0.02, -0.01, 0.1005],
            "rotation": [1, 0, 0, 0],
        },
    }
    data.update(changes)
    return data


def write(path: Path, data) -> Path:
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_round_trip_keeps_every_field(tmp_path):
    scene = Scene(
        name="tilted",
        reference=Placement("builtin:box", Pose([0.1, 0.2, 0.0], QUARTER_YAW)),
        object=Placement("builtin:cylinder", Pose([0.2, 0.1, 0.15], [0.5, 0.5, 0.5, 0.5])),
        relation="inclined",
        source="test",
    )
    path = save_scene(scene, tmp_path / "sub" / "tilted.json")
    loaded = load_scene(path)
    assert loaded.to_json() == scene.to_json()
    assert loaded.reference.pose == scene.reference.pose
    assert loaded.object.pose == scene.object.pose
    assert (loaded.name, loaded.relation, loaded.source) == ("tilted", "inclined", "test")
    np.testing.assert_array_equal(loaded.descriptor(), scene.descriptor())
    assert not list(tmp_path.glob("sub/*.tmp"))


def test_mesh_paths_resolve_relative_to_the_scene_file(tmp_path):
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(0.1, 0.1, 0.05)).export(tmp_path / "meshes" / "tray.stl")
    data = scene_data()
    data["reference"]["model"] = "meshes/tray.stl"
    scene = load_scene(write(tmp_path / "s.json", data))
    np.testing.assert_allclose(scene.reference_model().extents, [0.1, 0.1, 0.05], atol=1e-6)
    assert scene.descriptor().shape == (39,)


def test_optional_fields_default(tmp_path):
    data = scene_data()
    del data["relation"], data["reference"]["translation"]
    del data["name"]
    scene = load_scene(write(tmp_path / "plain.json", data))
    assert scene.name == "plain" and scene.relation is None and scene.source is None
    np.testing.assert_array_equal(scene.reference.pose.translation, [0, 0, 0])


def _broken(field_path: list, value) -> dict:
    data = scene_data()
    target = data
    for key in field_path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[field_path[-1]]
    else:
        target[field_path[-1]] = value
    return data


_DELETE = object()
BROKEN = {
    "wrong format": (["format"], "teachbot-scene/0", "format"),
    "no format": (["format"], _DELETE, "format"),
    "missing reference": (["reference"], _DELETE, "reference"),
    "missing object model": (["object", "model"], _DELETE, "object.model"),
    "missing rotation": (["object", "rotation"], _DELETE, "object.rotation"),
    "short translation": (["object", "translation"], [0, 0], "object.translation"),
    "text translation": (["object", "translation"], ["a", 0, 0], "object.translation"),
    "nan translation": (
        ["reference", "translation"],
        [float("nan"), 0, 0],
        "reference.translation",
    ),
    "non-unit quaternion": (["object", "rotation"], [1, 0, 0, 0.5], "object.rotation"),
    "zero quaternion": (["reference", "rotation"], [0, 0, 0, 0], "reference.rotation"),
    "model not a string": (["object", "model"], 3, "object.model"),
    "missing mesh": (["object", "model"], "no/such/mesh.obj", "object.model"),
    "placement not an object": (["object"], [1, 2], "object"),
    "relation not a string": (["relation"], 5, "relation"),
}


@pytest.mark.parametrize("case", BROKEN)
def test_invalid_fields_name_the_file_and_the_field(tmp_path, case):
    field_path, value, field = BROKEN[case]
    path = write(tmp_path / "broken.json", _broken(field_path, value))
    with pytest.raises(SceneFormatError) as info:
        load_scene(path)
    assert info.value.field == field
    message = str(info.value)
    assert str(path) in message and f"'{field}'" in message


def test_a_huge_quaternion_is_one_error_without_a_numpy_warning(tmp_path):
    import warnings

    path = write(tmp_path / "huge.json", _broken(["object", "rotation"], [1e200, 1e200, 0, 0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning would print before the error
        with pytest.raises(SceneFormatError, match=r"object\.rotation.*norm is inf"):
            load_scene(path)


def test_nan_literal_in_the_file_is_rejected(tmp_path):
    text = json.dumps(scene_data()).replace("0.1005", "NaN")
    with pytest.raises(SceneFormatError, match=r"object\.translation"):
        load_scene(write(tmp_path / "nan.json", text))


@pytest.mark.parametrize(
    "text", ["{not json", "", "[1, 2, 3]", '"a string"', json.dumps(scene_data())[:-5]]
)
def test_malformed_files_name_the_file(tmp_path, text):
    path = write(tmp_path / "bad.json", text)
    with pytest.raises(SceneFormatError) as info:
        load_scene(path)
    assert str(path) in str(info.value)


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(SceneFormatError, match="file not found"):
        load_scene(tmp_path / "absent.json")
    (tmp_path / "binary.json").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(SceneFormatError, match=r"binary\.json"):
        load_scene(tmp_path / "binary.json")


def test_relative_pose_is_in_the_gravity_aligned_frame_of_the_reference():
    base = scene_from_json(scene_data(), check_models=False)
    moved = Pose([0.3, -0.4, 0.0], QUARTER_YAW)  # the whole scene yawed and shifted
    turned = Scene(
        "turned",
        Placement("builtin:box", moved.compose(base.reference.pose)),
        Placement("builtin:cylinder", moved.compose(base.object.pose)),
    )
    assert turned.relative_pose() == base.relative_pose()
    np.testing.assert_allclose(turned.descriptor(), base.descriptor(), atol=3 / (144 * 60))
    # A tilted reference keeps its tilt in the relative pose (it changes the relation).
    tilt = Rotation.from_euler("x", 30, degrees=True).as_quat(scalar_first=True)
    tilted = Scene("tilted", Placement("builtin:box", Pose([0, 0, 0], tilt)), base.object)
    rel = tilted.relative_pose()
    np.testing.assert_allclose(rel.translation, base.object.pose.translation, atol=1e-12)
    assert rel.yaw() == pytest.approx(0.0, abs=1e-12)


def test_clouds_are_the_downsampled_models_in_world_pose():
    scene = scene_from_json(scene_data(), check_models=False)
    ref, obj = scene.clouds(0.03)
    expected = scene.object_model().downsampled(0.03) + np.array([0.02, -0.01, 0.1005])
    np.testing.assert_allclose(obj, expected, atol=1e-12)
    assert ref.shape == scene.reference_model().downsampled(0.03).shape
    yawed = Pose.from_rotation_matrix(yaw_rotation(0.3), [0, 0, 0])
    assert yawed.yaw() == pytest.approx(0.3)


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.json")), ids=lambda p: p.name)
def test_example_scenes_load_describe_and_do_not_collide(path):
    scene = load_scene(path)
    assert scene.reference.model.startswith("builtin:")
    assert scene.object.model.startswith("builtin:")
    assert not in_collision(
        scene.reference_model(), scene.reference.pose, scene.object_model(), scene.object.pose
    )
    descriptor = scene.descriptor()
    assert descriptor.shape == (39,) and np.all(np.isfinite(descriptor))
