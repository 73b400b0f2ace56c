"""Fixtures for the speech tests; the cane helpers (emulator process, guidance plugins) are shared."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "cane"))
