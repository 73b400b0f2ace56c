"""Rotations: the geodesic angle between two rotation matrices."""

from __future__ import annotations

import numpy as np

__all__ = ["angle_between_rotations"]


def angle_between_rotations(a: np.ndarray, b: np.ndarray) -> float:
    """Geodesic angle (rad) between two rotation matrices."""
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
