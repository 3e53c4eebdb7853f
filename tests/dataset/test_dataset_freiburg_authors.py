"""The Freiburg importer on a pose file in the authors' own format (made-up lines, real shape)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teachbot.datasets.freiburg import import_freiburg, read_freiburg
from teachbot.descriptor import describe
from teachbot.errors import InputError
from teachbot.geometry import (
    bowl_mesh,
    box_mesh,
    cylinder_mesh,
    load_model,
    open_box_mesh,
    voxel_downsample,
)

# Made-up lines in exactly the authors' shape: 'NAME: t; q ;[base ;]' with ', ' between numbers,
# a trailing ';' and trailing spaces, camel-case object names with digits, the base rotation on
# some lines only; one line without the trailing ';', one whose third field is 5 spaces (the
# authors' code ignores fields of 5 characters or fewer) and one whose third field is blank.
POSE_LINES = [
    "SmallBoxBase_tea1_0: 0.0100, -0.0200, 0.0600; 1, 0, 0, 0 ;",
    "SmallBoxBase_tea1_17: -0.0350, 0.0150, 0.0610; 0.7071068, 0, 0, 0.7071068 ;"
    "0.707107, 0.707107, 0, 0  ;",
    "KallaxDrawer2_coffeMensa_3: 0.2500, 0.0000, 0.0000; 0.9990, 0.0100, -0.0420, -0.0130 ;",
    "tea1_coffeMensa_9383: -0.00246, -0.0662, 0.0965; 6.12323e-17, 1, 0, 0 ;"
    "6.12323e-17, 1, 0, 0  ;",
    "bowlSal_tea1_42: 0.0041, -0.0120, 0.0100; 0.9986, 0.0114, -0.0465, -0.0159 ;     ;",
    "coffeMensa_SmallBoxBase_5: 0.2, 0.1, -0.02; 1, 0, 0, 0",
    "KallaxDrawer2_bowlSal_7049: -0.0062, 0.0036, 0.0200; 0.902918, 0.042676, -0.0219073, "
    "-0.42712 ;0.707107, -0, 0.707107, 0  ;   ",
    "SmallBoxBase_coffeMensa_8: 0.01, 0.02, 0.1; 1, 0, 0, 0 ;  ;",
]
LABELS = ["1", "1", "4", "0", "2", "4", "0", "0"]
# name -> (translation, rotation, base rotation or None), read off the lines above by hand
EXPECTED = {
    "SmallBoxBase_tea1_0": ([0.01, -0.02, 0.06], [1, 0, 0, 0], None),
    "SmallBoxBase_tea1_17": (
        [-0.035, 0.015, 0.061],
        [0.7071068, 0, 0, 0.7071068],
        [0.707107, 0.707107, 0, 0],
    ),
    "KallaxDrawer2_coffeMensa_3": ([0.25, 0.0, 0.0], [0.999, 0.01, -0.042, -0.013], None),
    "tea1_coffeMensa_9383": (
        [-0.00246, -0.0662, 0.0965],
        [6.12323e-17, 1, 0, 0],
        [6.12323e-17, 1, 0, 0],
    ),
    "bowlSal_tea1_42": ([0.0041, -0.012, 0.01], [0.9986, 0.0114, -0.0465, -0.0159], None),
    "coffeMensa_SmallBoxBase_5": ([0.2, 0.1, -0.02], [1, 0, 0, 0], None),
    "KallaxDrawer2_bowlSal_7049": (
        [-0.0062, 0.0036, 0.02],
        [0.902918, 0.042676, -0.0219073, -0.42712],
        [0.707107, -0.0, 0.707107, 0],
    ),
    "SmallBoxBase_coffeMensa_8": ([0.01, 0.02, 0.1], [1, 0, 0, 0], None),
}
NAMES = list(EXPECTED)


def write_objects(root):
    objects = root / "objects"
    objects.mkdir(parents=True, exist_ok=True)
    box_mesh((0.20, 0.15, 0.06)).export(objects / "SmallBoxBase.obj")
    box_mesh((0.04, 0.04, 0.08)).export(objects / "tea1.ply")
    cylinder_mesh(0.035, 0.10).export(objects / "coffeMensa.stl")
    open_box_mesh((0.30, 0.25, 0.12)).export(objects / "KallaxDrawer2.obj")
    bowl_mesh(0.07, 0.05).export(objects / "bowlSal.obj")
    return root


def write_authors_fixture(root, lines=POSE_LINES, labels=LABELS, pose_name="poses.txt"):
    write_objects(root)
    (root / pose_name).write_text("\n".join(lines) + "\n")
    names = [line.split(":")[0] for line in lines]
    (root / "labels.txt").write_text(
        "".join(f"{n}\t{lab}\n" for n, lab in zip(names, labels, strict=False))
    )
    return root


def rotation(q):
    return Rotation.from_quat(np.asarray(q, dtype=float), scalar_first=True).as_matrix()


def test_every_scene_is_imported_with_the_poses_of_the_file(tmp_path):
    root = write_authors_fixture(tmp_path / "fr")
    result = read_freiburg(root)
    assert result.pose_format == "authors"
    assert result.poses == root / "poses.txt" and result.labels == root / "labels.txt"
    dataset = result.dataset
    assert dataset.names == NAMES
    assert dataset.relations == LABELS
    for scene in dataset:
        translation, quaternion, base = EXPECTED[scene.name]
        ref_name, obj_name, _ = scene.name.split("_")
        assert scene.reference.model.startswith(f"objects/{ref_name}.")
        assert scene.object.model.startswith(f"objects/{obj_name}.")
        base_matrix = np.eye(3) if base is None else rotation(base)
        # the reference: turned by the base rotation alone, lifted to stand on the table
        assert np.allclose(scene.reference.pose.rotation_matrix, base_matrix, atol=1e-6)
        assert np.allclose(scene.reference.pose.translation[:2], 0.0)
        ref_vertices = scene.reference.pose.apply(scene.reference_model().mesh.vertices)
        assert ref_vertices[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        # the object: the file's rotation, the file's translation in the same (gravity) frame
        assert np.allclose(scene.object.pose.rotation_matrix, rotation(quaternion), atol=1e-6)
        offset = scene.object.pose.translation - scene.reference.pose.translation
        assert np.allclose(offset, translation, atol=1e-12)


def test_the_base_rotation_turns_the_reference_where_present(tmp_path):
    dataset = import_freiburg(write_authors_fixture(tmp_path / "fr"))
    # SmallBoxBase is 0.20 × 0.15 × 0.06 m; 90° about x stands it on its long side
    plain, turned = dataset["SmallBoxBase_tea1_0"], dataset["SmallBoxBase_tea1_17"]
    assert plain.reference.pose.translation[2] == pytest.approx(0.0)
    assert turned.reference.pose.translation[2] == pytest.approx(0.075)
    standing = turned.reference.pose.apply(turned.reference_model().mesh.vertices)
    assert np.ptp(standing, axis=0) == pytest.approx([0.20, 0.06, 0.15])
    # 180° about x turns tea1 (0.08 high, base at z = 0) upside down: lifted by its height
    upside_down = dataset["tea1_coffeMensa_9383"]
    assert upside_down.reference.pose.translation[2] == pytest.approx(0.08)
    # a blank or 5-space third field is no base rotation
    for name in ("bowlSal_tea1_42", "SmallBoxBase_coffeMensa_8"):
        assert np.allclose(dataset[name].reference.pose.rotation, [1, 0, 0, 0])


def test_descriptors_are_the_authors_recipe(tmp_path):
    """The descriptor of an imported scene is the one of the authors' code: the base rotation
    applied to the downsampled reference cloud, the object cloud moved by (t, R)."""
    root = write_authors_fixture(tmp_path / "fr")
    dataset = import_freiburg(root)
    for scene in dataset:
        translation, quaternion, base = EXPECTED[scene.name]
        ref = voxel_downsample(load_model(root / scene.reference.model).points)
        obj = voxel_downsample(load_model(root / scene.object.model).points)
        base_matrix = np.eye(3) if base is None else rotation(base)
        authors_ref = ref @ base_matrix.T
        authors_obj = obj @ rotation(quaternion).T + np.asarray(translation)
        world_ref, world_obj = scene.clouds()
        lift = scene.reference.pose.translation
        assert np.allclose(world_ref, authors_ref + lift, atol=1e-6)
        assert np.allclose(world_obj, authors_obj + lift, atol=1e-6)
        assert np.allclose(scene.descriptor(), describe(authors_ref, authors_obj), atol=1e-6)


def test_the_pose_file_is_found_or_named(tmp_path):
    root = write_authors_fixture(tmp_path / "fr", pose_name="simtrack_with_unit_gravity.txt")
    (root / "notes.txt").write_text("not a pose file\n")
    assert read_freiburg(root).poses.name == "simtrack_with_unit_gravity.txt"
    # a second file of that shape: ambiguous
    (root / "copy.txt").write_text((root / "simtrack_with_unit_gravity.txt").read_text())
    with pytest.raises(InputError, match=r"several pose files.*--poses"):
        read_freiburg(root)
    # named explicitly, from anywhere
    outside = tmp_path / "elsewhere.dat"
    outside.write_text("\n".join(POSE_LINES[:2]) + "\n")
    (root / "copy.txt").unlink()
    (root / "labels.txt").write_text("SmallBoxBase_tea1_0\t1\nSmallBoxBase_tea1_17\t1\n")
    assert import_freiburg(root, poses=outside).names == NAMES[:2]
    (root / "simtrack_with_unit_gravity.txt").unlink()
    with pytest.raises(InputError, match="no pose file"):
        read_freiburg(root)


def test_labels_from_labels_tsv_or_a_name_tab_label_file(tmp_path):
    root = write_authors_fixture(tmp_path / "fr")
    (root / "labels.txt").unlink()
    with pytest.raises(InputError, match="no label file"):
        read_freiburg(root)
    (root / "labels.tsv").write_text(
        "scene\tlabel\n" + "".join(f"{n}\t{lab}\n" for n, lab in zip(NAMES, LABELS, strict=True))
    )
    assert import_freiburg(root).relations == LABELS
    (root / "labels.tsv").unlink()
    (root / "relations.tsv").write_text(
        "".join(f"{n}\tr{lab}\n" for n, lab in zip(NAMES, LABELS, strict=True))
    )
    assert import_freiburg(root).relations == [f"r{lab}" for lab in LABELS]
    missing = "".join(f"{n}\t{lab}\n" for n, lab in zip(NAMES[1:], LABELS[1:], strict=True))
    (root / "relations.tsv").write_text(missing)
    with pytest.raises(InputError, match=r"poses\.txt:1: scene 'SmallBoxBase_tea1_0' has no label"):
        read_freiburg(root)


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ("SmallBoxBase_tea1_9 0.01, 0, 0; 1, 0, 0, 0 ;", "expected 'NAME: x, y, z;"),
        ("SmallBoxBase_tea1: 0.01, 0, 0; 1, 0, 0, 0 ;", "must be REFERENCE_OBJECT_INDEX"),
        ("Small_Box_tea1_9: 0.01, 0, 0; 1, 0, 0, 0 ;", "must be REFERENCE_OBJECT_INDEX"),
        ("SmallBoxBase_tea2_9: 0.01, 0, 0; 1, 0, 0, 0 ;", "object 'tea2' has no model"),
        ("SmallBoxBase_tea1_9: 0.01, 0; 1, 0, 0, 0 ;", "translation must be 3 numbers"),
        ("SmallBoxBase_tea1_9: 0.01,, 0, 0; 1, 0, 0, 0 ;", "translation must be"),
        ("SmallBoxBase_tea1_9: 0.01, 0, x; 1, 0, 0, 0 ;", "translation must be numbers"),
        ("SmallBoxBase_tea1_9: 0.01, 0, 25; 1, 0, 0, 0 ;", "beyond ±10 m"),
        ("SmallBoxBase_tea1_9: 0.01, 0, 0; 1, 0, 0, 0.5 ;", "rotation must be a unit quaternion"),
        ("SmallBoxBase_tea1_9: 0.01, 0, 0; 1, 0, nan, 0 ;", "rotation must be finite"),
        ("SmallBoxBase_tea1_9: 0.01, 0, 0 ;", "expected translation and rotation"),
        ("SmallBoxBase_tea1_9: 0, 0, 0; 1, 0, 0, 0 ;1,0,0;", "too short to be a quaternion"),
        ("SmallBoxBase_tea1_9: 0, 0, 0; 1, 0, 0, 0 ;1, 0, 0 ;", "base rotation must be 4"),
        (
            "SmallBoxBase_tea1_9: 0, 0, 0; 1, 0, 0, 0 ;0.7, 0.7, 0, 0 ;",
            "base rotation must be a unit",
        ),
        (
            "SmallBoxBase_tea1_9: 0, 0, 0; 1, 0, 0, 0 ;" + "1.0" + "0" * 100 + ", 0, 0, 0 ;",
            "100 or more",
        ),
        ("SmallBoxBase_tea1_9: 0, 0, 0; 1, 0, 0, 0 ;1, 0, 0, 0 ; 5 ;", "unexpected text"),
        ("SmallBoxBase_tea1_0: 0, 0, 0; 1, 0, 0, 0 ;", "listed twice (first on line 1)"),
        ("SmallBoxBase_tea1_9: 0, 0, 0; 1, 0, 0, 0 ; : ;", "more than one ':'"),
    ],
)
def test_a_broken_line_names_file_and_line(tmp_path, line, problem):
    lines = [*POSE_LINES[:2], line]
    root = write_authors_fixture(tmp_path / "fr", lines=lines, labels=["1", "1", "1"])
    with pytest.raises(InputError) as caught:
        import_freiburg(root, poses=root / "poses.txt")
    message = str(caught.value)
    assert f"{root / 'poses.txt'}:3:" in message and problem in message


def test_cli_imports_the_authors_format_and_writes_nothing_on_error(tmp_path, capsys):
    from teachbot.cli import main

    root = write_authors_fixture(tmp_path / "fr")
    out = tmp_path / "out"
    main(["dataset", "import-freiburg", str(root), "--out", str(out), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert summary["scenes"] == len(POSE_LINES) and summary["pose_format"] == "authors"
    assert summary["point_cloud_models"] == []
    from teachbot.datasets import load_dataset

    assert load_dataset(out).names == NAMES

    broken = write_authors_fixture(
        tmp_path / "broken", lines=[*POSE_LINES[:3], "tea1_tea1_1: 0, 0; 1, 0, 0, 0 ;"]
    )
    with pytest.raises(SystemExit) as exited:
        main(["dataset", "import-freiburg", str(broken), "--out", str(tmp_path / "out2")])
    assert exited.value.code == 2
    assert "poses.txt:4:" in capsys.readouterr().err
    assert not (tmp_path / "out2").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "fr", "out"]


def test_cli_takes_the_pose_and_label_files_by_name(tmp_path, capsys):
    from teachbot.cli import main

    root = write_objects(tmp_path / "fr")
    poses, labels = tmp_path / "gravity poses.txt", tmp_path / "my labels.dat"
    poses.write_bytes(b"\xef\xbb\xbf" + "\r\n".join(POSE_LINES).encode())  # BOM, CRLF
    labels.write_text("".join(f"{n}\t{lab}\n" for n, lab in zip(NAMES, LABELS, strict=True)))
    main(["dataset", "import-freiburg", str(root), "--poses", str(poses), "--labels", str(labels)])
    err = capsys.readouterr().err
    assert f"{len(NAMES)} scenes" in err and "(the authors' format)" in err
    assert str(poses) in err and str(labels) in err
