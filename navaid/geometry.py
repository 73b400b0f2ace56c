"""Small 2D geometry helpers shared by plugins: inside tests and distances."""

from __future__ import annotations

import numpy as np

__all__ = ["points_in_polygon", "point_segment_distance"]


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd (crossing number) inside test of (N, 2) points against a polygon (M, 2) → (N,)
    bool. Matplotlib's compiled point-in-path test: about 6x faster than the same test in numpy,
    which matters to callers that test thousands of small point sets per frame (guidance)."""
    from matplotlib.path import Path

    points = np.asarray(points, float).reshape(-1, 2)
    vertices = np.asarray(polygon, float).reshape(-1, 2)
    if len(vertices) < 3 or len(points) == 0:
        return np.zeros(len(points), bool)
    return Path(vertices, closed=False).contains_points(points)


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (N,) from (N, 2) points to the segment a–b."""
    points = np.asarray(points, float).reshape(-1, 2)
    a, b = np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    L2 = float(ab @ ab)
    s = np.zeros(len(points)) if L2 == 0 else np.clip((points - a) @ ab / L2, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)
