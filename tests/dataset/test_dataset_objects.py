"""The household object library."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.datasets import HOUSEHOLD_OBJECTS, object_kind
from teachbot.datasets.analysis import model_info
from teachbot.datasets.objects import KINDS
from teachbot.geometry import builtin_names, load_model

CONTAINERS = ["cup", "glass", "mug", "bowl_small", "bowl_large", "pot", "small_open_box", "drawer"]


def test_library_has_at_least_25_registered_models():
    assert len(HOUSEHOLD_OBJECTS) >= 25
    assert set(HOUSEHOLD_OBJECTS) <= set(builtin_names())
    for name in [
        "cereal_box",
        "tea_box",
        "sweetener_box",
        "milk_carton",
        "small_open_box",
        "small_box_lid",
        "drawer",
        "cup",
        "mug",
        "bowl_small",
        "bowl_large",
        "plate",
        "soda_can",
        "pot",
        "cleaner_bottle",
        "shampoo_bottle",
        "oil_bottle",
        "salt_shaker",
    ]:
        assert name in HOUSEHOLD_OBJECTS


@pytest.mark.parametrize("name", HOUSEHOLD_OBJECTS)
def test_model_frame_size_and_mesh_budget(name):
    model = load_model(f"builtin:{name}")
    lo, hi = model.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9)  # bottom on the table plane
    assert (lo[:2] + hi[:2]) / 2 == pytest.approx([0.0, 0.0], abs=1e-9)  # centred in x / y
    assert 0.01 <= max(model.extents) <= 0.40  # household sizes
    assert len(model.mesh.faces) <= 2000
    assert object_kind(name) in KINDS
    assert object_kind(f"builtin:{name}") == object_kind(name)


def test_unknown_model_has_no_kind():
    assert object_kind("not_a_model") is None


@pytest.mark.parametrize("name", CONTAINERS)
def test_containers_are_open_and_hollow(name):
    cavity = model_info(load_model(f"builtin:{name}")).cavity
    assert cavity is not None
    assert cavity.depth > 0.03
    assert cavity.floor < 0.01  # the cavity reaches down to the bottom
    assert cavity.inner_radius > 0.02  # room for a spoon-sized object


@pytest.mark.parametrize("name", ["cereal_box", "soda_can", "book", "small_box_lid", "plate"])
def test_closed_objects_have_no_cavity(name):
    assert model_info(load_model(f"builtin:{name}")).cavity is None


def test_boxes_have_flat_tops_with_four_corners():
    for name in ["cereal_box", "shoe_box", "cracker_box", "small_box_lid", "book"]:
        info = model_info(load_model(f"builtin:{name}"))
        assert info.flat_top
        assert len(info.corners) == 4
    assert not model_info(load_model("builtin:milk_carton")).flat_top  # gable top
    assert not model_info(load_model("builtin:bowl_large")).flat_top


def test_cup_holds_a_spoon_collision_free():
    from teachbot.geometry import Pose, in_collision

    cup, spoon = load_model("builtin:cup"), load_model("builtin:spoon")
    standing = Pose(np.array([0.0, 0.0, 0.006]))
    assert not in_collision(cup, Pose(), spoon, standing)


def test_builtin_names_resolve_without_importing_the_library_first():
    import subprocess
    import sys

    code = (
        "from teachbot.geometry import load_model; print(len(load_model('builtin:mug').mesh.faces))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert int(out.stdout) > 0


def test_instances_scale_their_family_and_keep_its_kind():
    from teachbot.datasets.objects import draw_instance, instance_spec, model_family

    spec = instance_spec("cereal_box", (0.5, 1.25, 2.0))
    model, family = load_model(spec), load_model("builtin:cereal_box")
    assert model.extents == pytest.approx(family.extents * [0.5, 1.25, 2.0])
    assert model.bounds[0][2] == pytest.approx(0.0, abs=1e-9)  # still on the table
    assert object_kind(spec) == "box" and model_family(spec) == "cereal_box"
    assert load_model(spec) is model  # cached
    info = model_info(model)
    assert info.top == pytest.approx(model_info(family).top * 2.0)
    rng = np.random.default_rng(0)
    cups = [draw_instance("cup", rng) for _ in range(20)]
    assert len(set(cups)) == 20
    for cup in cups:  # round things stay round, and containers stay open
        extents = load_model(cup).extents
        assert extents[0] == pytest.approx(extents[1], rel=1e-3)
        assert model_info(load_model(cup)).cavity is not None


@pytest.mark.parametrize(
    "spec", ["builtin:cup@9x1x1", "builtin:cup@1x1", "builtin:cup@axbxc", "builtin:cup@nanx1x1"]
)
def test_bad_instance_names_are_refused(spec):
    from teachbot.errors import ModelLoadError

    with pytest.raises(ModelLoadError):
        load_model(spec)


def test_unknown_family_is_refused():
    from teachbot.errors import ModelLoadError

    with pytest.raises(ModelLoadError, match="unknown"):
        load_model("builtin:teapot@1x1x1")
