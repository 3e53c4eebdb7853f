"""``teachbot eval knn`` and ``eval tsne`` on a small synthetic stand-in dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from teachbot.cli import cli, main
from teachbot.evaluation.knn import dataset_splits, knn_experiment, success_rate
from teachbot.metrics import DISPLAY_NAMES, METRIC_NAMES


@pytest.fixture
def patched(monkeypatch, fake_dataset):
    import teachbot.datasets as datasets

    monkeypatch.setattr(datasets, "default_dataset", lambda seed=0: fake_dataset)
    return fake_dataset


def test_success_rate_counts_majorities():
    distances = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 9.0], [0.1, 0.2, 0.3, 0.4, 0.5, 9.0]])
    similar = np.array([[1, 1, 1, 0, 0, 1], [1, 1, 0, 0, 0, 1]], dtype=float)
    assert success_rate(distances, similar, k=5) == 0.5


def test_knn_experiment_fits_on_training_scenes_only(fake_dataset, monkeypatch):
    import teachbot.evaluation.knn as knn

    seen = []
    original = knn.make_metric

    def spy(kind, **params):
        metric = original(kind, **params)
        fit = metric.fit

        def recording_fit(X, Y=None):
            seen.append(len(X))
            return fit(X, Y)

        metric.fit = recording_fit
        return metric

    monkeypatch.setattr(knn, "make_metric", spy)
    splits = dataset_splits(fake_dataset)
    result = knn_experiment(
        fake_dataset.X, fake_dataset.similarity(), splits[:2], methods=["euclidean", "lmnn"]
    )
    assert seen == [90, 90, 90, 90]
    assert [m.name for m in result.methods] == ["Euclidean", "LMNN"]
    assert all(len(m.scores) == 2 for m in result.methods)


def test_eval_knn_json(patched):
    result = CliRunner().invoke(cli, ["eval", "knn", "--splits", "2", "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["k"] == 5 and payload["splits"] == 2
    names = [m["name"] for m in payload["methods"]]
    assert names == [DISPLAY_NAMES[n] for n in METRIC_NAMES]
    for method in payload["methods"]:
        assert 0.0 <= method["mean"] <= 1.0 and method["std"] >= 0.0
        assert ("fit_seconds" in method) == (method["name"] in {"LMNN", "Chi2-LMNN", "GB-LMNN"})


def test_eval_knn_table(patched):
    result = CliRunner().invoke(cli, ["eval", "knn", "--splits", "1"])
    assert result.exit_code == 0, result.output
    assert "Accuracy (%)" in result.stdout and "GB-LMNN" in result.stdout


def test_eval_knn_bad_input_exits_2(patched, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "knn", "--splits", "99"])
    assert exc.value.code == 2
    assert "splits" in capsys.readouterr().err


def test_eval_tsne_writes_png(patched, tmp_path):
    out = tmp_path / "tsne.png"
    result = CliRunner().invoke(cli, ["eval", "tsne", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    payload = json.loads(result.stdout)
    assert payload["train_relations"] == ["on_top", "inside", "next_to"]


def test_eval_tsne_accepts_spaced_names(patched, tmp_path):
    out = tmp_path / "t.svg"
    args = ["eval", "tsne", "--out", str(out), "--train-relations", "on top,Next to", "--json"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["train_relations"] == ["on_top", "next_to"]
    assert out.read_text().lstrip().startswith("<?xml")


def test_eval_tsne_unknown_relation_exits_2(patched, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "tsne", "--out", str(tmp_path / "t.png"), "--train-relations", "floating"])
    assert exc.value.code == 2


def test_eval_lists_generalize_when_present():
    import importlib.util

    result = CliRunner().invoke(cli, ["eval", "--help"])
    assert "knn" in result.output and "tsne" in result.output
    present = importlib.util.find_spec("teachbot.cli.evaluate_generalize") is not None
    assert ("generalize" in result.output) == present
