"""`teachbot imitate` and `teachbot eval generalize` from the command line: output and bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from teachbot.cli import main
from teachbot.descriptor import get_preset
from teachbot.geometry import DEFAULT_LEAF, Pose, load_model, tilt_degrees
from teachbot.scene import Placement, Scene, load_scene, save_scene
from tests.imitation.helpers import COARSE, EuclideanMetric


class _FittedMetric(EuclideanMetric):
    """A stand-in for a prior fitted on iros2017 descriptors (blocks 18, 18, 3)."""

    name = "lmnn"
    block_sizes = (18, 18, 3)


@pytest.fixture()
def fake_prior(monkeypatch):
    import teachbot.cli.imitate as imitate

    def resolve(name, db_path, preset, leaf, seed):
        return _FittedMetric(), "test prior", get_preset(preset or "iros2017")

    monkeypatch.setattr(imitate, "resolve_metric", resolve)


def _run(args, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    out, err = capsys.readouterr()
    return exit_info.value.code, out, err


def _grid_args():
    return ["--step", str(COARSE.step), "--rotations", "2"]


def test_imitate_describes_the_demos_as_the_database_prior_was_fitted(tmp_path):
    """Without --preset: the prior's preset for the database's metric, else iros2017."""
    from teachbot.cli.imitate import resolve_metric
    from teachbot.metrics import baseline
    from teachbot.store import Store
    from teachbot.store.building import populate

    path = tmp_path / "oriented.sqlite"
    scenes = [
        Scene(f"s{i}", Placement("builtin:box", Pose()), Placement("builtin:cylinder", Pose()))
        for i in range(2)
    ]
    with Store.create_empty(path) as store:
        populate(
            store, scenes, np.zeros((2, 57)), baseline("euclidean"), preset="iros2017-oriented"
        )

    def preset(name, given=None):
        return resolve_metric(name, path, given, DEFAULT_LEAF, 0)[2].name

    assert preset(None) == "iros2017-oriented"
    assert preset(None, "iros2017") == "iros2017"  # --preset given: it wins (and is checked)
    assert preset("euclidean") == "iros2017"  # a named metric: the default


def test_imitate_json_and_scene_file(demo, tmp_path, capsys, fake_prior):
    out_file = tmp_path / "placed.json"
    try:
        main(
            [
                "imitate",
                "--demo",
                str(demo),
                "--reference",
                "builtin:box",
                "--object",
                "builtin:cylinder",
                "--top",
                "2",
                "--json",
                "--out",
                str(out_file),
                "--paper-search",
                *_grid_args(),
            ]
        )
    except SystemExit as exc:
        assert exc.code in (0, None)
    out, _ = capsys.readouterr()
    payload = json.loads(out)
    assert len(payload["poses"]) == 2
    searched = COARSE.with_top_level(load_model("builtin:box"), load_model("builtin:cylinder"))
    assert payload["evaluated"] == 2 * searched.count
    best = payload["poses"][0]
    assert (
        set(best) == {"translation", "rotation", "loss", "collision_free"}
        and best["collision_free"]
    )
    placed = load_scene(out_file)
    assert placed.reference.model == "builtin:box" and placed.relation == "on_top"
    assert np.allclose(placed.object.pose.translation, best["translation"])


def test_imitate_places_as_teach_does_unless_paper_search(demo, capsys, fake_prior, monkeypatch):
    import teachbot.cli.imitate as imitate
    from teachbot.imitation import Grid, SearchOptions

    seen = []

    def fake_search(*args, **kwargs):
        seen.append((args[4], kwargs))
        raise SystemExit(0)

    monkeypatch.setattr(imitate, "search_pose", fake_search)
    args = ["imitate", "--demo", str(demo), "--reference", "builtin:box"]
    args += ["--object", "builtin:cylinder", *_grid_args()]
    for extra in ([], ["--paper-search"]):
        _run([*args, *extra], capsys)
    (placed, placed_kwargs), (paper, paper_kwargs) = seen
    grid = Grid(step=COARSE.step)
    assert placed == SearchOptions.placement(grid=grid, rotations=2)
    assert placed_kwargs["demo_tilts"] is not None
    assert [c.touches for c in placed_kwargs["demo_contacts"]] == ["reference"]
    assert paper == SearchOptions.paper(grid=grid, rotations=2)
    assert paper_kwargs["demo_tilts"] is None and paper_kwargs["demo_contacts"] is None


def test_imitate_says_when_no_pose_rests_as_the_demos_did(demo, capsys, fake_prior, monkeypatch):
    import teachbot.cli.imitate as imitate
    from teachbot.imitation import Candidate, SearchResult

    def unmatched(*args, **kwargs):
        pose = Pose(np.array([0.0, 0.0, 0.2]))
        return SearchResult(poses=[Candidate(pose, 0.1)], evaluated=1, seconds=0.1, matched=False)

    monkeypatch.setattr(imitate, "search_pose", unmatched)
    args = ["imitate", "--demo", str(demo), "--reference", "builtin:box"]
    try:
        main([*args, "--object", "builtin:cylinder", *_grid_args()])
    except SystemExit as exc:
        assert exc.code in (0, None)
    out, err = capsys.readouterr()
    assert "0.1000" in out  # the table still lists the pose
    assert "no pose rests as the demos' objects did" in err


def test_imitate_match_tilt_keeps_the_demo_tilt(tmp_path, capsys, fake_prior):
    lying = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])  # 90° about x
    demo = save_scene(
        Scene(
            "lying demo",
            Placement("builtin:box", Pose()),
            Placement("builtin:cylinder", Pose(np.array([0.25, 0.0, 0.03]), lying)),
        ),
        tmp_path / "lying.json",
    )
    args = ["imitate", "--demo", str(demo), "--reference", "builtin:box"]
    args += ["--object", "builtin:cylinder", "--top", "3", "--json", *_grid_args()]
    try:
        main([*args, "--paper-search", "--match-tilt", "--tilt-tolerance", "5"])
    except SystemExit as exc:
        assert exc.code in (0, None)
    poses = json.loads(capsys.readouterr().out)["poses"]
    assert len(poses) == 3
    for pose in poses:
        tilt = tilt_degrees(Pose(np.zeros(3), np.array(pose["rotation"])).rotation_matrix)
        assert abs(tilt - 90.0) <= 5.0


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--preset", "paper-text"], "preset"),
        (["--grid-z", "0.2", "0.1"], "empty"),
        (["--top", "0"], "--top"),
        (["--match-tilt", "--tilt-tolerance", "-5"], "--tilt-tolerance"),
    ],
)
def test_imitate_bad_options_exit_2(demo, capsys, fake_prior, extra, message):
    code, out, err = _run(
        [
            "imitate",
            "--demo",
            str(demo),
            "--reference",
            "builtin:box",
            "--object",
            "builtin:cylinder",
            *_grid_args(),
            *extra,
        ],
        capsys,
    )
    assert code == 2
    assert out == ""
    assert err.startswith("error:") and message in err and err.count("\n") == 1


def test_imitate_unloadable_model_exit_2(demo, tmp_path, capsys, fake_prior):
    broken = tmp_path / "broken.obj"
    broken.write_text("this is not a mesh\n")
    for spec in (str(tmp_path / "missing.obj"), str(broken), "builtin:no_such_thing"):
        code, _, err = _run(
            ["imitate", "--demo", str(demo), "--reference", spec, "--object", "builtin:cylinder"],
            capsys,
        )
        assert code == 2, spec
        assert err.startswith("error:") and err.count("\n") == 1


def test_imitate_bad_demo_file_exit_2(tmp_path, capsys, fake_prior):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = _run(
        [
            "imitate",
            "--demo",
            str(bad),
            "--reference",
            "builtin:box",
            "--object",
            "builtin:cylinder",
        ],
        capsys,
    )
    assert code == 2 and "bad.json" in err


def test_console_script_exit_code_is_2(demo):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "teachbot",
            "imitate",
            "--demo",
            str(demo),
            "--reference",
            "builtin:box",
            "--object",
            "builtin:cylinder",
            "--metric",
            "nonsense",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert "unknown metric" in result.stderr and result.stdout == ""


def test_eval_generalize_bad_options_exit_2(capsys):
    for args in (["--orders", "0"], ["--metrics", "lmnn,bogus"], ["--plot", "curve.txt"]):
        code, out, err = _run(["eval", "generalize", *args], capsys)
        assert code == 2, args
        assert out == "" and err.startswith("error:")
