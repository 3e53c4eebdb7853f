"""``teachbot describe``: labelled histograms, ``--json``, and bad input → exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from teachbot.cli import cli, main
from teachbot.cli.common import PRESET_HELP
from teachbot.descriptor import PRESETS
from teachbot.scene import load_scene

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
ON_BOX = EXAMPLES / "cylinder_on_box.json"
BESIDE = EXAMPLES / "cup_beside_box.json"


def run(*args: str):
    result = CliRunner().invoke(cli, ["describe", *args], catch_exceptions=False)
    return result


def test_text_output_shows_the_three_labelled_histograms():
    result = run(str(ON_BOX))
    assert result.exit_code == 0
    out = result.stdout
    assert str(ON_BOX) in out and "iros2017" in out
    for title in ("h_θ", "h_φ", "h_d"):
        assert title in out
    assert "0– 10°" in out and "170–180°" in out
    assert "≤6 cm" in out and "6–20 cm" in out and ">20 cm" in out
    bins = [line for line in out.splitlines() if line.startswith("  ")]
    assert len(bins) == 39
    values = [float(line.split()[-2] if "█" in line else line.split()[-1]) for line in bins]
    np.testing.assert_allclose(values, load_scene(ON_BOX).descriptor(), atol=5e-5)


def test_json_output_lists_each_scene_with_39_numbers():
    result = run(str(ON_BOX), str(BESIDE), "--json")
    assert result.exit_code == 0
    payload = json.loads(result.stdout)
    assert [item["scene"] for item in payload] == [str(ON_BOX), str(BESIDE)]
    for item in payload:
        assert len(item["descriptor"]) == 39
        assert all(isinstance(v, float) for v in item["descriptor"])
    np.testing.assert_allclose(payload[0]["descriptor"], load_scene(ON_BOX).descriptor())
    assert payload[0]["descriptor"] != payload[1]["descriptor"]


def test_preset_and_leaf_options():
    result = run(str(ON_BOX), "--json", "--preset", "paper-text", "--leaf", "0.02")
    assert result.exit_code == 0
    (item,) = json.loads(result.stdout)
    expected = load_scene(ON_BOX).descriptor("paper-text", 0.02)
    np.testing.assert_allclose(item["descriptor"], expected)
    text = run(str(ON_BOX), "--preset", "paper-text").stdout
    assert "160–180°" in text and "170–180°" not in text  # 20° bins
    oriented = run(str(ON_BOX), "--json", "--preset", "iros2017-oriented")
    (item,) = json.loads(oriented.stdout)
    assert len(item["descriptor"]) == 57
    np.testing.assert_allclose(item["descriptor"][:39], load_scene(ON_BOX).descriptor())
    assert (
        "h_o  the object's own points against gravity"
        in run(str(ON_BOX), "--preset", "iros2017-oriented").stdout
    )
    extended = run(str(ON_BOX), "--preset", "iros2017-extended").stdout
    assert "h_c  the object's points over the reference's footprint" in extended
    assert "beside a corner" in extended


def test_preset_help_tells_every_preset():
    help_text = run("--help").stdout
    for name in PRESETS:
        assert f"{name}," in PRESET_HELP and name in help_text, name  # "NAME, what it is"


BAD_INPUT = [
    ('{"format": "teachbot-scene/1", "name": "x"}', []),
    ("{not json", []),
    (None, []),  # the file does not exist
    (ON_BOX.read_text(), ["--leaf", "-1"]),
]


def _scene_file(tmp_path: Path, content: str | None) -> Path:
    path = tmp_path / "scene.json"
    if content is not None:
        path.write_text(content)
    return path


@pytest.mark.parametrize(("content", "args"), BAD_INPUT)
def test_bad_input_exits_2_with_one_line_on_stderr(tmp_path, capsys, content, args):
    path = _scene_file(tmp_path, content)
    with pytest.raises(SystemExit) as info:
        main(["describe", str(path), *args])
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    if not args:
        assert str(path) in lines[0]


def test_console_command_exits_2_on_a_bad_file(tmp_path):
    """The same through a real process (the console entry point, no traceback)."""
    path = _scene_file(tmp_path, "{not json")
    proc = subprocess.run(
        [sys.executable, "-m", "teachbot", "describe", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and str(path) in proc.stderr
