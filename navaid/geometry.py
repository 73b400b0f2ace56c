"""Small 2D geometry helpers shared by plugins (numpy only): inside tests and distances."""

from __future__ import annotations

import numpy as np

__all__ = ["points_in_polygon", "point_segment_distance"]


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd inside test of (N, 2) points against a simple polygon (M, 2) → (N,) bool."""
    points = np.asarray(points, float).reshape(-1, 2)
    a = np.asarray(polygon, float).reshape(-1, 2)
    b = np.roll(a, -1, axis=0)
    x, y = points[:, 0:1], points[:, 1:2]
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.count_nonzero(crosses & (x < x_cross), axis=1) % 2) == 1


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (N,) from (N, 2) points to the segment a–b."""
    points = np.asarray(points, float).reshape(-1, 2)
    a, b = np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    L2 = float(ab @ ab)
    s = np.zeros(len(points)) if L2 == 0 else np.clip((points - a) @ ab / L2, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)
