"""Importing the Freiburg Spatial Relations dataset layout (on a small hand-written fixture)."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.datasets import classify_relation, import_freiburg, load_dataset
from teachbot.datasets.freiburg import split_scene_name
from teachbot.errors import InputError
from teachbot.geometry import box_mesh, open_cup_mesh

HEADER = "name;translation;rotation;base rotation\n"
ROWS = [
    # a can-sized box standing on top of a book-sized box
    "big_box_small_box_1;0.01,0.02,0.0305;1,0,0,0;1,0,0,0",
    # the same, the reference turned 90° about gravity
    "big_box_small_box_2;-0.03,0.0,0.0305;1,0,0,0;0.7071068,0,0,0.7071068",
    # the small box inside the cup
    "cup_small_box_1;0,0,0.006;1,0,0,0;1,0,0,0",
    # the small box on the table beside the big box
    "big_box_small_box_3;0.2,0,0.0005;1,0,0,0;1,0,0,0",
]
LABELS = ["on_top", "on_top", "inside", "next_to"]


def write_fixture(root, rows=ROWS, labels=LABELS):
    (root / "objects").mkdir(parents=True, exist_ok=True)
    box_mesh((0.24, 0.17, 0.03)).export(root / "objects" / "big_box.obj")
    box_mesh((0.04, 0.04, 0.06)).export(root / "objects" / "small_box.obj")
    open_cup_mesh(0.045, 0.10).export(root / "objects" / "cup.obj")
    (root / "scenes.txt").write_text(HEADER + "\n".join(rows) + "\n")
    names = [row.split(";")[0] for row in rows]
    (root / "labels.tsv").write_text(
        "scene\tlabel\n" + "".join(f"{n}\t{lab}\n" for n, lab in zip(names, labels, strict=False))
    )
    splits = root / "cross_validation_splits"
    splits.mkdir(exist_ok=True)
    (splits / "split1_train.txt").write_text("\n".join(names[:-1]) + "\n")
    (splits / "split1_test.txt").write_text(names[-1] + "\n")
    return root


def test_import_reads_scenes_labels_and_splits(tmp_path):
    dataset = import_freiburg(write_fixture(tmp_path / "freiburg"))
    assert dataset.names == [row.split(";")[0] for row in ROWS]
    assert dataset.relations == LABELS
    assert dataset.splits == [(dataset.names[:3], dataset.names[3:])]
    first = dataset["big_box_small_box_1"]
    assert first.reference.model.endswith("big_box.obj") and first.object.model.endswith(
        "small_box.obj"
    )
    assert np.allclose(first.relative_pose().translation, [0.01, 0.02, 0.0305])
    turned = dataset["big_box_small_box_2"]
    assert turned.reference.pose.yaw() == pytest.approx(np.pi / 2)
    # as in the authors' code the base rotation turns the reference alone: the translation
    # is in the gravity frame at the reference's origin, not turned with it
    assert np.allclose(turned.object.pose.translation[:2], [-0.03, 0.0], atol=1e-9)
    for scene in dataset:
        assert scene.source == "freiburg"
        assert classify_relation(scene) == scene.relation
    assert dataset.descriptors().shape == (4, 39)


def test_an_empty_base_rotation_is_none_and_poses_may_be_named(tmp_path):
    # the dataset's own loader reads an empty fourth field as no base rotation
    rows = [*ROWS[:3], "big_box_small_box_3;0.2,0,0.0005;1,0,0,0;"]
    root = write_fixture(tmp_path / "freiburg", rows=rows)
    beside = import_freiburg(root)["big_box_small_box_3"]
    assert np.allclose(beside.reference.pose.rotation, [1, 0, 0, 0])
    assert np.allclose(beside.object.pose.translation, [0.2, 0.0, 0.0005])
    moved = tmp_path / "poses.csv"
    (root / "scenes.txt").rename(moved)
    with pytest.raises(InputError, match="no pose file"):
        import_freiburg(root)
    assert import_freiburg(root, poses=moved).names == [r.split(";")[0] for r in rows]


def test_load_dataset_reads_a_freiburg_folder_too(tmp_path):
    root = write_fixture(tmp_path / "freiburg")
    assert load_dataset(root).names == import_freiburg(root).names


def test_import_and_write_teachbot_layout(tmp_path):
    dataset = import_freiburg(write_fixture(tmp_path / "freiburg"))
    from teachbot.datasets import write_dataset

    write_dataset(dataset, tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out" / "objects").iterdir()) == [
        "big_box.obj",
        "cup.obj",
        "small_box.obj",
    ]
    loaded = load_dataset(tmp_path / "out")
    assert loaded.relations == LABELS
    assert np.allclose(loaded.descriptors(), dataset.descriptors())


@pytest.mark.parametrize(
    ("row", "problem"),
    [
        ("big_box_small_box_9;0,0;1,0,0,0;1,0,0,0", "translation must be 3 numbers"),
        ("big_box_small_box_9;0,0,x;1,0,0,0;1,0,0,0", "translation must be numbers"),
        ("big_box_small_box_9;0,0,0;2,0,0,0;1,0,0,0", "rotation must be a unit quaternion"),
        ("big_box_small_box_9;0,0,0;1,0,0,0;1,0,0", "base rotation must be 4 numbers"),
        ("big_box_small_box_9;0,0,0;1,0,0,0", "expected 4"),
        ("big_box_teapot_1;0,0,0;1,0,0,0;1,0,0,0", "does not name two objects"),
        ("big_box_small_box_9;nan,0,0;1,0,0,0;1,0,0,0", "must be finite"),
    ],
)
def test_broken_row_names_file_and_line(tmp_path, row, problem):
    root = write_fixture(tmp_path / "freiburg", rows=[*ROWS[:2], row], labels=LABELS[:3])
    with pytest.raises(InputError) as caught:
        import_freiburg(root)
    message = str(caught.value)
    assert "scenes.txt:4:" in message and problem in message


def test_labels_and_scenes_must_match(tmp_path):
    root = write_fixture(tmp_path / "freiburg", labels=LABELS[:3])
    with pytest.raises(
        InputError, match=r"scenes\.txt:5: scene 'big_box_small_box_3' has no label"
    ):
        import_freiburg(root)


def test_missing_parts(tmp_path):
    with pytest.raises(InputError, match="not found"):
        import_freiburg(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no object models"):
        import_freiburg(tmp_path / "empty")


def test_cli_import_is_all_or_nothing(tmp_path, capsys):
    from teachbot.cli import main

    root = write_fixture(tmp_path / "freiburg", rows=[*ROWS[:2], "broken"], labels=LABELS[:3])
    with pytest.raises(SystemExit) as exited:
        main(["dataset", "import-freiburg", str(root), "--out", str(tmp_path / "out")])
    assert exited.value.code == 2
    assert "scenes.txt:4" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["freiburg"]


def test_scene_names_are_split_into_objects():
    objects = {"cereal_box", "box", "cup", "small_cup"}
    assert split_scene_name("cereal_box_cup_3", objects) == ("cereal_box", "cup")
    assert split_scene_name("cup__small_cup", objects) == ("cup", "small_cup")
    assert split_scene_name("box-cup-17", objects) == ("box", "cup")
    with pytest.raises(ValueError, match="does not name"):
        split_scene_name("plate_cup_1", objects)
