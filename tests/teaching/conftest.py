import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import standin


@pytest.fixture(autouse=True)
def standin_metric(monkeypatch):
    standin.install(monkeypatch)
