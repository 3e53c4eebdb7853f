"""`SearchOptions`: presets, bounds on every number, the cost estimate, saving; and the CLI's
refusals before any work (issue 18: `--step 1e-4` allocated 239 GiB, `--upright 1000000`
38.8 GiB, `--rotations 1000000` ran > 200 s, `--seed -1` was a numpy error, `--out` into an
unwritable place failed only after the search)."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from teachbot.cli import main
from teachbot.errors import InputError
from teachbot.imitation import (
    MAX_POSES,
    Grid,
    SearchOptionError,
    SearchOptions,
    grid_for,
    options_summary,
    search_pose,
)
from tests.imitation.helpers import COARSE


def test_presets_paper_is_the_default_and_placement_is_how_teach_places():
    assert SearchOptions.paper() == SearchOptions()
    paper = SearchOptions.paper()
    assert (paper.rotations, paper.top, paper.upright_yaws, paper.grid) == (10, 5, 0, None)
    assert not (paper.match_tilt or paper.require_support or paper.require_stable or paper.refine)
    placement = SearchOptions.placement()
    assert placement.match_tilt and placement.require_support and placement.require_stable
    assert SearchOptions.placement(top=1).top == 1


def test_options_are_frozen_and_stability_implies_support():
    options = SearchOptions()
    with pytest.raises(AttributeError):
        options.top = 3  # type: ignore[misc]
    assert SearchOptions(require_stable=True).require_support
    assert options.replace(top=3).top == 3 and options.top == 5


@pytest.mark.parametrize(
    "changes",
    [
        {"rotations": 0},
        {"rotations": 1_000_000},
        {"rotations": 2.5},
        {"rotations": True},
        {"upright_yaws": -1},
        {"upright_yaws": 1_000_000},
        {"top": 0},
        {"top": 10**9},
        {"seed": -1},
        {"seed": 2**40},
        {"leaf": 0.0},
        {"leaf": 1e-5},
        {"leaf": float("inf")},
        {"leaf": float("nan")},
        {"tilt_tolerance": -1.0},
        {"tilt_tolerance": 1e9},
        {"support_tolerance": -0.01},
        {"support_tolerance": float("nan")},
        {"workers": 0},
        {"chunk": 0},
        {"max_checks": 0},
        {"preset": "no-such-preset"},
        {"grid": np.zeros((1, 3))},
        {"grid": Grid(x=(-1e6, 1e6))},
    ],
)
def test_every_number_has_a_range(changes):
    with pytest.raises(SearchOptionError) as info:
        SearchOptions(**changes)
    assert isinstance(info.value, InputError)
    assert next(iter(changes)).split("_")[0] in str(info.value)


def test_estimate_counts_the_poses_the_search_describes(
    box, cylinder, euclidean, on_top_descriptor
):
    options = SearchOptions(grid=COARSE, rotations=2, upright_yaws=2)
    estimate = options.estimate(box, cylinder)
    result = search_pose(on_top_descriptor, euclidean, box, cylinder, options)
    assert estimate.poses == result.evaluated
    assert estimate.bytes > estimate.poses  # several arrays per pose
    default = SearchOptions().estimate(box, cylinder)
    assert default.poses == 10 * grid_for(box, cylinder).with_top_level(box, cylinder).count
    # With the demos' tilts it counts the rotation sets the search will use, exactly.
    tilted = options.replace(match_tilt=True)
    for tilts in ([0.0], [3.0, 45.0, 88.0, 120.0] * 20):
        demos = np.repeat(on_top_descriptor, len(tilts), axis=0)
        estimate = tilted.estimate(box, cylinder, tilts)
        result = search_pose(demos, euclidean, box, cylinder, tilted, demo_tilts=tilts)
        assert estimate.poses == result.evaluated


def test_the_grid_holds_the_height_just_above_the_reference_top(
    box, cylinder, euclidean, on_top_descriptor
):
    """A 4 cm grid's levels (0, 4, 8, 12 cm, …) miss the box's top (10 cm) by 2 cm; the
    search's grid also holds the cylinder standing 2 mm above it, and finds it there."""
    from teachbot.imitation.grid import TOP_CLEARANCE

    coarse = Grid(step=0.04)
    top = 0.10 + TOP_CLEARANCE
    assert not np.isclose(coarse.z_axis(), top).any()
    grid = SearchOptions(grid=coarse).search_grid(box, cylinder)
    assert np.isclose(grid.z_axis(), top).sum() == 1
    assert grid.shape == (11, 11, 7) and len(grid.translations()) == grid.count
    assert np.isclose(grid.halved().z_axis(), top).sum() == 1
    assert Grid.from_json(grid.to_json()) == grid
    options = SearchOptions(grid=coarse, rotations=2, top=1)
    best = search_pose(on_top_descriptor, euclidean, box, cylinder, options).best
    assert best.pose.translation == pytest.approx([0.0, 0.0, top], abs=1e-9)


@pytest.mark.parametrize(
    "changes",
    [
        {"grid": Grid(step=1e-4)},  # 4,001 × 4,001 × 2,001 translations
        {"upright_yaws": 360, "grid": Grid(step=0.002)},
        {"rotations": 10_000},
    ],
)
def test_search_over_the_limit_is_refused_before_it_starts(
    box, cylinder, euclidean, on_top_descriptor, changes
):
    options = SearchOptions(**changes)
    estimate = options.estimate(box, cylinder)
    assert estimate.poses > MAX_POSES
    began = time.perf_counter()
    with pytest.raises(InputError, match=r"would describe [\d,]+ poses .* the limit is"):
        search_pose(on_top_descriptor, euclidean, box, cylinder, options)
    assert time.perf_counter() - began < 5.0


def test_match_tilt_needs_the_demos_tilts(box, cylinder, euclidean, on_top_descriptor):
    options = SearchOptions(grid=COARSE, rotations=2, match_tilt=True)
    with pytest.raises(InputError, match="tilt"):
        search_pose(on_top_descriptor, euclidean, box, cylinder, options)


def test_json_round_trip_and_summary():
    options = SearchOptions.placement(grid=Grid(step=0.05), upright_yaws=4, seed=np.int64(3))
    data = options.to_json()
    import json

    assert json.loads(json.dumps(data)) == data
    assert SearchOptions.from_json(data) == options
    summary = options_summary(data)
    assert "match_tilt=True" in summary and "upright_yaws=4" in summary and "step 0.05" in summary
    assert "[" not in summary  # shown as text in Rich and Textual
    assert options_summary(None) == "search options not recorded"
    assert options_summary({"rotations": -3}) == "search options not readable"
    assert options_summary(SearchOptions().to_json()) == "the paper's search"
    for bad in ({"no_such_option": 1}, {"preset": ["x"]}, {"grid": "x"}, {"top": "5"}, []):
        with pytest.raises(InputError):
            SearchOptions.from_json(bad)


# --------------------------------------------------------------------------- the CLI


@pytest.fixture()
def no_metric(monkeypatch):
    """Fail the test if the command gets as far as choosing a metric (training one takes
    minutes): every refusal here must come before that."""
    import teachbot.cli.imitate as imitate

    def refuse(*args):
        raise AssertionError("the command went on to load or train a metric")

    monkeypatch.setattr(imitate, "resolve_metric", refuse)


def _imitate(demo, capsys, *args):
    command = ["imitate", "--demo", str(demo), "--reference", "builtin:box"]
    with pytest.raises(SystemExit) as info:
        main([*command, "--object", "builtin:cylinder", *args])
    out, err = capsys.readouterr()
    return info.value.code, out, err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--step", "1e-4"], r"would describe [\d,]+ poses .*limit is 20,000,000 poses"),
        (["--upright", "1000000"], r"--upright must be within \[0, 360\], got 1,000,000"),
        (["--rotations", "1000000"], r"--rotations must be within \[1, 10,000\]"),
        (["--seed", "-1"], r"--seed'?:? .*(must be within|not in the range)"),
        (["--leaf", "1e-5"], r"--leaf must be within"),
        (["--top", "0"], r"--top must be within"),
        (["--tilt-tolerance", "nan"], r"--tilt-tolerance must be within"),
    ],
)
def test_cli_refuses_out_of_range_options_in_one_line(demo, capsys, no_metric, args, message):
    began = time.perf_counter()
    code, out, err = _imitate(demo, capsys, *args)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1, err
    assert __import__("re").search(message, err), err
    assert time.perf_counter() - began < 10.0


def test_cli_refuses_an_out_file_under_a_regular_file_before_searching(
    demo, tmp_path, capsys, no_metric
):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("x")
    code, out, err = _imitate(demo, capsys, "--out", str(blocker / "placed.json"))
    assert code == 2 and out == ""
    assert "cannot write --out" in err and "is not a folder" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_cli_refuses_an_out_file_in_a_read_only_folder(demo, tmp_path, capsys, no_metric):
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        code, _, err = _imitate(demo, capsys, "--out", str(folder / "placed.json"))
    finally:
        folder.chmod(0o700)
    assert code == 2 and "not writable" in err
