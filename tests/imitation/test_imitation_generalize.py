"""Pieces of the generalization experiment that run without the whole protocol."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.errors import InputError
from teachbot.evaluation.generalize import GeneralizeOptions, average_precision


def test_average_precision_of_perfect_worst_and_tied_rankings():
    correct = np.array([True] * 15 + [False] * 60)
    assert average_precision(np.arange(75.0), correct) == pytest.approx(1.0)
    worst = average_precision(-np.arange(75.0), correct)
    assert worst == pytest.approx(np.mean([(i + 1) / (60 + i + 1) for i in range(15)]))
    # Ties give no credit for the candidates' order: all equal = the share of correct ones.
    assert average_precision(np.zeros(75), correct) == pytest.approx(15 / 75)


def test_average_precision_needs_a_correct_candidate():
    with pytest.raises(ValueError):
        average_precision(np.arange(3.0), np.zeros(3, dtype=bool))


def test_generalize_options_are_the_papers_setup_and_checked():
    options = GeneralizeOptions()
    assert (options.steps, options.per_step, options.neighbours) == (6, 5, 8)
    assert options.demos == [5, 10, 15, 20, 25, 30]
    assert GeneralizeOptions(metrics=["lmnn"]).metrics == ("lmnn",)
    for bad in ({"orders": 0}, {"workers": 0}, {"steps": 0}, {"metrics": ()}):
        with pytest.raises(InputError):
            GeneralizeOptions(**bad)
    with pytest.raises(AttributeError):
        options.orders = 3  # type: ignore[misc]


@pytest.mark.timeout(300)
def test_one_order_end_to_end_from_the_command_line(tmp_path):
    """`teachbot eval generalize` on the real dataset: sessions, local metrics, JSON, plot."""
    import json
    import subprocess
    import sys

    plot = tmp_path / "curve.png"
    options = ["--orders", "1", "--metrics", "euclidean,lmnn", "--workers", "2", "--json"]
    run = subprocess.run(
        [sys.executable, "-m", "teachbot", "eval", "generalize", *options, "--plot", str(plot)],
        capture_output=True,
        text=True,
        timeout=280,
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["demos"] == [5, 10, 15, 20, 25, 30]
    assert len(result["relations"]) == 5
    for kind in ("euclidean", "lmnn"):
        curve = result["metrics"][kind]
        assert len(curve["map"]) == 6
        assert all(15 / 75 / 2 < ap <= 1.0 for ap in curve["map"]), curve["map"]
        # No neighbour of the first five demos shows the new relation: a local metric.
        assert curve["local_metric_share"][0] == 1.0
        assert curve["mean_eps_nn"][0] == 0.0
    # Later steps find the relation's earlier demos among the neighbours.
    assert max(result["metrics"]["lmnn"]["mean_eps_nn"][1:]) > 0.0
    assert plot.stat().st_size > 10_000


@pytest.mark.slow
def test_the_extra_blocks_rank_what_they_were_made_for_better():
    """With the relation's first five demos, plain Euclidean distance ranks the 75
    candidates between the new objects better where each block carries what the relation is
    defined by: h_o for lying on top and upside down on top (iros2017-oriented against the
    authors' 39 values), h_c for over the edge (iros2017-extended against oriented)."""
    from teachbot.datasets import default_dataset
    from teachbot.evaluation.generalize import build_tasks, candidate_losses
    from teachbot.metrics import make_metric

    dataset = default_dataset(0)
    metric = make_metric("euclidean")
    scores = {}
    for preset in ("iros2017", "iros2017-oriented", "iros2017-extended"):
        scores[preset] = {
            task.relation: average_precision(
                candidate_losses(task.descriptors[:5], metric, task.candidate_descriptors),
                task.correct,
            )
            for task in build_tasks(dataset, preset=preset)
        }
    for relation in ("lying_on_top", "upside_down_on_top"):
        assert scores["iros2017-oriented"][relation] > scores["iros2017"][relation], scores
    edge = {preset: scores[preset]["over_the_edge"] for preset in scores}
    assert edge["iros2017-extended"] > edge["iros2017-oriented"], scores
