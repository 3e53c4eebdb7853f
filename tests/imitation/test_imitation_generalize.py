"""Pieces of the generalization experiment that run without the whole protocol."""

from __future__ import annotations

import numpy as np
import pytest

from teachbot.evaluation.generalize import average_precision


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
