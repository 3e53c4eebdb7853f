"""`teachbot dataset generate / preview`."""

from __future__ import annotations

import json

import pytest

from teachbot.cli import main
from teachbot.datasets import load_dataset


def run(args, capsys):
    with pytest.raises(SystemExit) as exited:
        main(args)
    captured = capsys.readouterr()
    return exited.value.code, captured.out, captured.err


def run_ok(args, capsys):
    try:
        main(args)
    except SystemExit as exc:  # click may exit 0 explicitly
        assert exc.code in (0, None)
    return capsys.readouterr()


def test_generate_json_and_layout(tmp_path, capsys):
    out = tmp_path / "small"
    captured = run_ok(
        [
            "dataset",
            "generate",
            "--out",
            str(out),
            "--seed",
            "2",
            "--scenes",
            "12",
            "--held-out",
            "2",
            "--json",
        ],
        capsys,
    )
    summary = json.loads(captured.out)  # JSON alone on stdout
    assert summary["scenes"] == 22 and summary["base_scenes"] == 12
    assert (
        summary["relations"] == {r: 2 for r in summary["relations"]}
        and len(summary["relations"]) == 6
    )
    assert (
        summary["held_out"] == {r: 2 for r in summary["held_out"]} and len(summary["held_out"]) == 5
    )
    assert summary["objects"] >= 5 and summary["seconds"] >= 0
    loaded = load_dataset(out)
    assert len(loaded) == 22 and sum(loaded.held_out) == 10 and len(loaded.splits) == 15
    assert all(len(test) == 3 for _, test in loaded.splits)


def test_generate_is_deterministic(tmp_path, capsys):
    for name in ("a", "b"):
        run_ok(
            [
                "dataset",
                "generate",
                "--out",
                str(tmp_path / name),
                "--scenes",
                "6",
                "--held-out",
                "0",
            ],
            capsys,
        )
    for path in (tmp_path / "a" / "scenes").iterdir():
        assert path.read_text() == (tmp_path / "b" / "scenes" / path.name).read_text()


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    code, out, err = run(
        ["dataset", "generate", "--out", str(tmp_path / "x"), "--scenes", "2"], capsys
    )
    assert (
        code == 2
        and out == ""
        and err.strip().startswith("error:")
        and len(err.strip().splitlines()) == 1
    )
    code, _, err = run(
        ["dataset", "preview", str(tmp_path / "nowhere"), "--out", str(tmp_path / "s.png")], capsys
    )
    assert code == 2 and "dataset folder not found" in err


def test_preview_writes_a_png(dataset, tmp_path, capsys):
    from teachbot.datasets import write_dataset

    picks = [n for n in dataset.names if n.endswith("_0001")][:3]
    write_dataset(dataset.subset(picks), tmp_path / "few")
    run_ok(
        [
            "dataset",
            "preview",
            str(tmp_path / "few"),
            "--out",
            str(tmp_path / "sheet.png"),
            "--per-relation",
            "1",
        ],
        capsys,
    )
    data = (tmp_path / "sheet.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000
