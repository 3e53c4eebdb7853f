"""Fixtures of the core tests (the C++ reference outputs live in `core_reference`)."""

from __future__ import annotations

import pytest
from core_reference import ReferenceLeaf, reference_leaf


@pytest.fixture(scope="session")
def coarse() -> ReferenceLeaf:
    """The 3 cm reference clouds (144 × 60 points)."""
    return reference_leaf("leaf0.03")


@pytest.fixture(scope="session")
def fine() -> ReferenceLeaf:
    """The 1 cm reference clouds (1,286 × 452 points)."""
    return reference_leaf("leaf0.01")
