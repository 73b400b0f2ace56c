"""Free-space and scene-orientation metrics (numpy only).

* :func:`polygon_area`: exact (shoelace) area of a simple polygon.
* :func:`intersection_area`: area of the intersection of two simple polygons (convex or not) by
  scanlines: along each horizontal line the inside intervals of both polygons are exact (edge
  crossings, even-odd rule) and their common length is summed; the lines are ``rows`` evenly spaced
  mid-points over the common y-range (midpoint rule in y). The error is below
  (y-range / rows) × (sum of the two perimeters) / 2 and far smaller in practice (it only arises in
  the rows next to vertices); 4000 rows over 10 m give < 0.1 % for room-sized polygons.
* :func:`polygon_iou`, :func:`unsafe_area`: IoU and the predicted free area the truth does not
  call free (m² and fraction of the prediction).
* :func:`plane_normal_error_deg`, :func:`manhattan_error_deg`: orientation errors in degrees, the
  latter optionally modulo the symmetries of the Manhattan frame.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = [
    "polygon_area",
    "intersection_area",
    "polygon_iou",
    "unsafe_area",
    "plane_normal_error_deg",
    "manhattan_error_deg",
    "polygon_camera_to_world",
    "MANHATTAN_SYMMETRIES",
]


def _as_polygon(poly) -> np.ndarray:
    p = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    if len(p) and np.allclose(p[0], p[-1]):
        p = p[:-1]
    return p


def polygon_area(poly) -> float:
    """Area (m²) of the simple polygon ``poly`` (N, 2), either orientation."""
    p = _as_polygon(poly)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def _crossings(p: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """x of the crossings of the polygon's edges with each horizontal line ``ys`` (rows, edges);
    +inf where an edge does not cross (half-open rule: an edge covers y0 ≤ y < y1)."""
    q = np.roll(p, -1, axis=0)
    y0, y1 = p[:, 1][None, :], q[:, 1][None, :]
    x0, x1 = p[:, 0][None, :], q[:, 0][None, :]
    y = ys[:, None]
    cross = ((y0 <= y) & (y < y1)) | ((y1 <= y) & (y < y0))
    with np.errstate(divide="ignore", invalid="ignore"):
        x = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.where(cross, x, np.inf)


def intersection_area(a, b, rows: int = 4000) -> float:
    """Area (m²) of the intersection of the simple polygons ``a`` and ``b`` (N, 2); see the
    module docstring for the method and its error."""
    pa, pb = _as_polygon(a), _as_polygon(b)
    if len(pa) < 3 or len(pb) < 3:
        return 0.0
    lo = max(pa[:, 1].min(), pb[:, 1].min())
    hi = min(pa[:, 1].max(), pb[:, 1].max())
    if hi <= lo:
        return 0.0
    h = (hi - lo) / rows
    ys = lo + h * (np.arange(rows) + 0.5)
    xa, xb = _crossings(pa, ys), _crossings(pb, ys)
    x = np.concatenate([xa, xb], axis=1)
    tag_a = np.concatenate([np.ones(xa.shape, bool), np.zeros(xb.shape, bool)], axis=1)
    order = np.argsort(x, axis=1)
    xs = np.take_along_axis(x, order, axis=1)
    ta = np.take_along_axis(tag_a, order, axis=1)
    finite = np.isfinite(xs)
    in_a = np.cumsum(ta & finite, axis=1) % 2 == 1
    in_b = np.cumsum(~ta & finite, axis=1) % 2 == 1
    with np.errstate(invalid="ignore"):
        gaps = np.diff(xs, axis=1)
    both = in_a[:, :-1] & in_b[:, :-1] & finite[:, 1:]
    return float(np.where(both, gaps, 0.0).sum() * h)


def polygon_iou(pred, truth, rows: int = 4000) -> float:
    """Intersection over union of two simple polygons (0 when both are empty)."""
    inter = intersection_area(pred, truth, rows)
    union = polygon_area(pred) + polygon_area(truth) - inter
    return float(inter / union) if union > 0 else 0.0


def unsafe_area(pred, truth, rows: int = 4000) -> tuple[float, float]:
    """(m², fraction of the predicted area) of the predicted free space that lies outside the true
    free space: inside an obstacle's footprint, beyond a wall, or anywhere the truth does not call
    walkable (conservative: an area the truth leaves out because it is hidden counts too)."""
    area = polygon_area(pred)
    if area <= 0:
        return 0.0, 0.0
    outside = max(area - intersection_area(pred, truth, rows), 0.0)
    return float(outside), float(outside / area)


def polygon_camera_to_world(polygon_camera, T_world_camera) -> np.ndarray:
    """(N, 2) world x, y of camera-frame polygon vertices (N, 3), through T_world_camera (4×4)."""
    p = np.asarray(polygon_camera, dtype=np.float64).reshape(-1, 3)
    T = np.asarray(T_world_camera, dtype=np.float64)
    return (p @ T[:3, :3].T + T[:3, 3])[:, :2]


def plane_normal_error_deg(plane_a, plane_b) -> float:
    """Angle (deg) between the normals of two planes [a, b, c, d] (signs respected: both are
    expected to point up)."""
    na, nb = np.asarray(plane_a, float)[:3], np.asarray(plane_b, float)[:3]
    c = na @ nb / (np.linalg.norm(na) * np.linalg.norm(nb))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _signed_permutations() -> list[np.ndarray]:
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            m[range(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    return out


#: The 24 proper rotations that map the set of Manhattan axes {±x, ±y, ±z} onto itself.
MANHATTAN_SYMMETRIES: list[np.ndarray] = _signed_permutations()


def manhattan_error_deg(R_est, R_true, symmetry: str = "none") -> float:
    """Rotation error (deg) between two R_abs_camera (or R_world_camera) matrices.

    ``symmetry``: ``none`` (the axes' labels and signs count: x must be the chosen front, z up);
    ``yaw`` (modulo the 4 quarter turns about z: the Manhattan directions with z up, whichever
    horizontal one is called x); ``full`` (modulo all 24 axis permutations/sign changes)."""
    Re, Rt = np.asarray(R_est, float)[:3, :3], np.asarray(R_true, float)[:3, :3]
    if symmetry == "none":
        group = [np.eye(3)]
    elif symmetry == "yaw":
        group = [S for S in MANHATTAN_SYMMETRIES if S[2, 2] == 1.0]
    elif symmetry == "full":
        group = MANHATTAN_SYMMETRIES
    else:
        raise ValueError(f"symmetry must be none, yaw or full, not {symmetry!r}")
    best = np.pi
    for S in group:
        c = (np.trace((S @ Re).T @ Rt) - 1.0) / 2.0
        best = min(best, float(np.arccos(np.clip(c, -1.0, 1.0))))
    return float(np.degrees(best))
