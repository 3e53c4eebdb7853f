"""Shared fixtures: the default synthetic dataset, generated once per test session."""

from __future__ import annotations

import time

import pytest

from teachbot.datasets import default_dataset


@pytest.fixture(scope="session")
def generated():
    """(dataset, seconds it took to generate)."""
    started = time.perf_counter()
    dataset = default_dataset(0)
    return dataset, time.perf_counter() - started


@pytest.fixture(scope="session")
def dataset(generated):
    return generated[0]
