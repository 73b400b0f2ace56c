"""Shared test helpers: where ../shared/data is, and a skip when it is absent."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
NAVAID = [sys.executable, "-m", "navaid.cli"]


def shared_data(name: str) -> Path:
    """Path of a ../shared/data folder; skips the test when it is not there."""
    path = SHARED_DATA / name
    if not path.exists():
        pytest.skip(f"needs ../shared/data/{name} beside the checkout (absent here)")
    return path


def run_navaid(*args: str, env: dict | None = None, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    """Run the `navaid` CLI in a subprocess with this interpreter."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([*NAVAID, *args], capture_output=True, text=True, env=full_env, timeout=timeout, **kw)
