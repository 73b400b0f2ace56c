"""Fixtures of the odometry tests: the shared TUM data (skipped when absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


@pytest.fixture
def tum(request) -> Path:
    """A ../shared/data TUM folder named by the test's parameter; skips when it is absent."""
    path = SHARED_DATA / request.param
    if not path.exists():
        pytest.skip(f"needs ../shared/data/{request.param} beside the checkout (absent here)")
    return path
