"""Writing and reading the dataset folder layout."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.datasets import Dataset, load_dataset, write_dataset
from teachbot.errors import InputError
from teachbot.geometry import in_collision


@pytest.fixture(scope="module")
def written(dataset, tmp_path_factory):
    root = tmp_path_factory.mktemp("layout") / "synthetic"
    write_dataset(dataset, root)
    return root


def test_layout_files(written, dataset):
    scenes = sorted(p.stem for p in (written / "scenes").glob("*.json"))
    assert scenes == sorted(dataset.names)
    lines = (written / "labels.tsv").read_text().splitlines()
    assert lines[0] == "scene\trelation\theld_out"
    assert lines[1] == "on_top_0001\ton_top\t0"
    assert sum(line.endswith("\t1") for line in lines[1:]) == 150
    for i in range(1, 16):
        train = (written / "cross_validation_splits" / f"split{i}_train.txt").read_text().split()
        test = (written / "cross_validation_splits" / f"split{i}_test.txt").read_text().split()
        assert (train, test) == tuple(dataset.splits[i - 1])


def test_round_trip_keeps_every_scene_and_none_collides(written, dataset):
    loaded = load_dataset(written)
    assert loaded.names == dataset.names
    assert loaded.relations == dataset.relations
    assert loaded.held_out == dataset.held_out
    assert loaded.splits == dataset.splits
    for scene in loaded:
        original = dataset[scene.name]
        assert scene.object.pose == original.object.pose
        ref, obj = scene.reference_model(), scene.object_model()
        assert not in_collision(ref, scene.reference.pose, obj, scene.object.pose), scene.name
    assert np.allclose(loaded.descriptors(), dataset.descriptors())


def test_rewrite_replaces_a_dataset_but_not_other_folders(dataset, tmp_path):
    small = dataset.subset(dataset.names[:3])
    target = tmp_path / "out"
    write_dataset(dataset.subset(dataset.names[:5]), target)
    write_dataset(small, target)
    assert len(list((target / "scenes").iterdir())) == 3
    other = tmp_path / "precious"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="not empty"):
        write_dataset(small, other)
    assert (other / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "precious"]  # no leftovers


def _write_minimal(root, dataset, labels_text):
    write_dataset(dataset.subset(dataset.names[:2]), root)
    (root / "labels.tsv").write_text(labels_text)


def test_broken_labels_name_file_and_line(dataset, tmp_path):
    root = tmp_path / "d"
    a, b = dataset.names[:2]
    _write_minimal(root, dataset, f"scene\trelation\theld_out\n{a}\ton_top\t0\n{b}\ton_top\n")
    with pytest.raises(InputError, match=r"labels\.tsv:3: expected 3"):
        load_dataset(root)
    _write_minimal(root, dataset, f"scene\trelation\theld_out\n{a}\ton_top\tmaybe\n")
    with pytest.raises(InputError, match=r"labels\.tsv:2: held_out must be 0 or 1"):
        load_dataset(root)
    _write_minimal(root, dataset, "name\tthing\n")
    with pytest.raises(InputError, match=r"labels\.tsv:1: header"):
        load_dataset(root)
    _write_minimal(root, dataset, f"scene\tlabel\n{a}\ton_top\nmissing_scene\ton_top\n")
    with pytest.raises(InputError, match=r"missing_scene\.json: scene file not found"):
        load_dataset(root)


def test_split_naming_unknown_scene(dataset, tmp_path):
    root = tmp_path / "d"
    write_dataset(dataset.subset(dataset.names[:2]), root)
    splits = root / "cross_validation_splits"
    (splits / "split1_train.txt").write_text(f"{dataset.names[0]}\nghost\n")
    (splits / "split1_test.txt").write_text(f"{dataset.names[1]}\n")
    with pytest.raises(InputError, match=r"split1_train\.txt:2: unknown scene 'ghost'"):
        load_dataset(root)


def test_freiburg_style_labels_without_held_out_column(dataset, tmp_path):
    root = tmp_path / "d"
    a, b = dataset.names[:2]
    _write_minimal(root, dataset, f"scene\tlabel\n{a}\tsomething\n{b}\tother\n")
    loaded = load_dataset(root)
    assert loaded.relations == ["something", "other"] and loaded.held_out == [False, False]


def test_dataset_views_and_validation(dataset):
    assert len(dataset.base()) == 546 and len(dataset.held_out_scenes()) == 150
    assert dataset.base().splits == dataset.splits and dataset.held_out_scenes().splits == []
    assert dataset.index("inside_0001") == dataset.names.index("inside_0001")
    with pytest.raises(ValueError, match="duplicate"):
        Dataset([dataset[0], dataset[0]], [False, False], [])
    with pytest.raises(ValueError):
        Dataset([dataset[0]], [], [])
