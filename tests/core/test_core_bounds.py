"""Every input has a bound: coordinates, leaf sizes, seeds, mesh sizes, and where meshes live."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from teachbot.errors import InputError, ModelLoadError, SceneFormatError
from teachbot.geometry import box_mesh, load_model
from teachbot.scene import load_scene, scene_from_json

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, cwd: Path | None = None, env: dict | None = None):
    import os

    return subprocess.run(
        [sys.executable, "-m", "teachbot", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
    )


def one_line_exit_2(result, message: str) -> None:
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and message in lines[0], lines


def scene_json(ref="builtin:box", obj="builtin:box", translation=(0.0, 0.0, 0.2)) -> dict:
    return {
        "format": "teachbot-scene/1",
        "name": "s",
        "reference": {"model": ref, "rotation": [1, 0, 0, 0]},
        "object": {"model": obj, "translation": list(translation), "rotation": [1, 0, 0, 0]},
    }


def write_scene(path: Path, **kwargs) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(scene_json(**kwargs)))
    return path


# --------------------------------------------------------------------------- coordinates


@pytest.mark.parametrize("value", [1e308, -1e308, 100.5, -1000.0])
def test_far_translations_are_refused(value):
    with pytest.raises(SceneFormatError, match="within 100 m"):
        scene_from_json(scene_json(translation=(value, 0.0, 0.0)), check_models=False)


def test_translations_within_the_range_are_kept():
    scene = scene_from_json(scene_json(translation=(99.0, -99.0, 0.5)), check_models=False)
    assert scene.object.pose.translation.tolist() == [99.0, -99.0, 0.5]


# --------------------------------------------------------------------------- leaf and seed


@pytest.mark.parametrize("leaf", [1e-5, 0.0, -0.03, float("inf"), float("nan"), 2.0, "abc"])
def test_leaf_outside_its_range(leaf):
    from teachbot.geometry import check_leaf

    with pytest.raises(InputError, match="leaf"):
        check_leaf(leaf)


@pytest.mark.parametrize("leaf", ["1e-5", "inf", "nan", "0"])
def test_describe_leaf_one_line(leaf):
    result = cli("describe", "--leaf", leaf, str(ROOT / "examples" / "cylinder_on_box.json"))
    one_line_exit_2(result, "--leaf must be between")


def test_library_refuses_a_tiny_leaf_before_work():
    model = load_model("builtin:box")
    with pytest.raises(InputError, match="leaf"):
        model.downsampled(1e-5)


@pytest.mark.parametrize("seed", ["-1", str(2**32), "1e3"])
def test_seed_range_one_line(seed, tmp_path):
    result = cli("retrain", "--seed", seed, "--db", str(tmp_path / "none.sqlite"))
    one_line_exit_2(result, "--seed")
    assert not (tmp_path / "none.sqlite").exists()


# --------------------------------------------------------------------------- meshes


def _obj(path: Path, vertices, faces) -> Path:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices]
    lines += [f"f {a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_three_identical_points(tmp_path):
    path = _obj(tmp_path / "dot.obj", [(0.1, 0.1, 0.1)] * 3, [(1, 2, 3)])
    with pytest.raises(ModelLoadError):
        load_model(path)


@pytest.mark.parametrize("scale", [1e-30, 1e30])
def test_absurd_scales(tmp_path, scale):
    box = box_mesh([0.1, 0.1, 0.1])
    path = tmp_path / f"box{scale:g}.obj"
    box.apply_scale(scale)
    box.export(path)
    with pytest.raises(ModelLoadError, match=r"across|surface|holds no"):
        load_model(path)


def test_degenerate_mesh_through_the_cli(tmp_path):
    _obj(tmp_path / "dot.obj", [(0.0, 0.0, 0.0)] * 3, [(1, 2, 3)])
    scene = write_scene(tmp_path / "s.json", obj="dot.obj")
    one_line_exit_2(cli("describe", str(scene)), "dot.obj")


def _binary_stl(path: Path, triangles: int, keep: int | None = None) -> Path:
    mesh = box_mesh([0.1, 0.1, 0.1])
    data = trimesh.exchange.stl.export_stl(mesh)
    assert struct.unpack("<I", data[80:84])[0] == len(mesh.faces)
    data = data[:80] + struct.pack("<I", triangles) + data[84:]
    path.write_bytes(data if keep is None else data[:keep])
    return path


def test_truncated_stl_is_reported_as_truncated(tmp_path):
    path = _binary_stl(tmp_path / "cut.stl", 12, keep=84 + 50 * 5 + 7)
    with pytest.raises(ModelLoadError, match="truncated binary STL: its header promises 12"):
        load_model(path)


def test_truncated_stl_through_the_cli(tmp_path):
    _binary_stl(tmp_path / "cut.stl", 12, keep=300)
    scene = write_scene(tmp_path / "s.json", obj="cut.stl")
    one_line_exit_2(cli("describe", str(scene)), "truncated")


def test_charset_normalizer_is_installed():
    # trimesh decodes text meshes with it; without it a broken STL said "No module named".
    import charset_normalizer  # noqa: F401


def test_mesh_file_size_is_capped_before_reading(tmp_path, monkeypatch):
    path = _obj(tmp_path / "big.obj", [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)], [(1, 2, 3)])
    monkeypatch.setenv("TEACHBOT_MAX_MESH_BYTES", "10")
    monkeypatch.setattr(trimesh, "load", lambda *a, **k: pytest.fail("read before the check"))
    with pytest.raises(ModelLoadError, match="TEACHBOT_MAX_MESH_BYTES"):
        load_model(path)


def test_face_count_is_capped_by_streaming(tmp_path, monkeypatch):
    n = 200
    vertices = [(0.001 * i, 0.0, 0.0) for i in range(n)] + [(0.0, 0.1, 0.0)]
    faces = [(i + 1, i + 2, n + 1) for i in range(n - 1)]
    path = _obj(tmp_path / "many.obj", vertices, faces)
    monkeypatch.setenv("TEACHBOT_MAX_MESH_FACES", "50")
    monkeypatch.setattr(trimesh, "load", lambda *a, **k: pytest.fail("read before the check"))
    with pytest.raises(ModelLoadError, match="at most 50"):
        load_model(path)


def test_stl_header_claiming_too_many_triangles(tmp_path, monkeypatch):
    path = _binary_stl(tmp_path / "claims.stl", 12)
    monkeypatch.setenv("TEACHBOT_MAX_MESH_FACES", "5")
    with pytest.raises(ModelLoadError, match="12 triangles"):
        load_model(path)


# --------------------------------------------------------------------------- mesh locations


@pytest.fixture
def outside_mesh(tmp_path):
    mesh_dir = tmp_path / "elsewhere"
    mesh_dir.mkdir()
    box_mesh([0.1, 0.1, 0.1]).export(mesh_dir / "box.obj")
    return mesh_dir / "box.obj"


@pytest.mark.parametrize("how", ["relative", "absolute"])
def test_meshes_outside_the_scene_folder_are_refused(tmp_path, outside_mesh, how):
    model = "../elsewhere/box.obj" if how == "relative" else str(outside_mesh)
    scene = write_scene(tmp_path / "scenes" / "s.json", obj=model)
    with pytest.raises(SceneFormatError, match="outside the scene's folder"):
        load_scene(scene)
    one_line_exit_2(cli("describe", str(scene)), "--allow-outside-meshes")


def test_allow_outside_meshes(tmp_path, outside_mesh):
    from teachbot.scene import allow_outside_meshes

    scene = write_scene(tmp_path / "scenes" / "s.json", obj="../elsewhere/box.obj")
    allow_outside_meshes(True)
    try:
        assert load_scene(scene).object_model().mesh.faces.shape[0] > 0
    finally:
        allow_outside_meshes(False)
    result = cli("--allow-outside-meshes", "describe", str(scene))
    assert result.returncode == 0, result.stderr


def test_meshes_inside_the_folder_still_load(tmp_path):
    (tmp_path / "meshes").mkdir()
    box_mesh([0.1, 0.1, 0.1]).export(tmp_path / "meshes" / "b.obj")
    scene = write_scene(tmp_path / "s.json", obj="meshes/b.obj")
    assert np.isfinite(load_scene(scene).descriptor()).all()
