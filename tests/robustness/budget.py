"""Example counts of the property-based tests: modest by default (suite time); set
``NAVAID_FUZZ_EXAMPLES=20`` to run twenty times as many when hunting bugs."""

from __future__ import annotations

import os


def examples(default: int) -> int:
    """``default`` × the ``NAVAID_FUZZ_EXAMPLES`` factor (1 when unset)."""
    return max(1, int(default * float(os.environ.get("NAVAID_FUZZ_EXAMPLES", "1"))))
