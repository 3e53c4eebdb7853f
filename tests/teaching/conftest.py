import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import standin


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "real_metrics: use teachbot.metrics instead of the stand-in metric"
    )


@pytest.fixture(autouse=True)
def standin_metric(request, monkeypatch):
    if "real_metrics" not in request.keywords:
        standin.install(monkeypatch)
