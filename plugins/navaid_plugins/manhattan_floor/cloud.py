"""Organised point cloud and PCA normals from a depth image (camera frame, OpenCV axes, metres).

The cloud is sampled on a regular pixel grid (every ``stride``-th pixel) so that it stays organised:
the PCA normal of a point is computed from the points of the k×k grid window around it with box
filters (sums of x, y, z and their products), then the smallest eigenvector of each 3×3 covariance
in closed form (trigonometric solution of the characteristic cubic), one numba loop over the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from navaid import Frame

__all__ = ["GridCloud", "grid_cloud"]


@dataclass
class GridCloud:
    """Points on a pixel grid.

    ``points`` (h, w, 3) camera-frame metres (0 where invalid); ``valid`` (h, w) bool; ``normals``
    (h, w, 3) unit PCA normals facing the camera (0 where not planar enough); ``planar`` (h, w) bool
    where a normal is defined; ``pixels`` (h, w, 2) the (u, v) pixel of each grid point.
    """

    points: np.ndarray
    valid: np.ndarray
    normals: np.ndarray
    planar: np.ndarray
    pixels: np.ndarray


def _frame_points(frame: Frame, stride: int, max_range: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid points (h, w, 3), their validity and their pixels, from ``frame.points`` or depth."""
    if frame.points is not None:
        pts = np.asarray(frame.points, dtype=np.float64)[::stride, ::stride]
        h, w = pts.shape[:2]
        v, u = np.mgrid[0:h, 0:w] * stride
        z = pts[..., 2]
    else:
        depth = np.asarray(frame.depth)[::stride, ::stride].astype(np.float64)
        h, w = depth.shape
        v, u = np.mgrid[0:h, 0:w] * stride
        k = frame.intrinsics
        z = depth
        pts = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=-1)
    valid = np.isfinite(z) & (z > 0.05) & (z < max_range)
    pts = np.where(valid[..., None], pts, 0.0)
    return pts, valid, np.stack([u, v], axis=-1).astype(np.float64)


@numba.njit(cache=True, nogil=True)
def _smallest_eigenvector(a: float, b: float, c: float, d: float, e: float, f: float) -> tuple[float, float, float, float]:
    """Unit eigenvector (x, y, z) of the smallest eigenvalue of the symmetric matrix
    [[a, d, f], [d, b, e], [f, e, c]] and its surface variation λ_min / trace (closed form:
    trigonometric solution of the characteristic cubic, then the largest cross product of two
    rows of C − λ_min I); variation NaN where the matrix is isotropic or degenerate."""
    q = (a + b + c) / 3.0
    aq, bq, cq = a - q, b - q, c - q
    p = np.sqrt((aq * aq + bq * bq + cq * cq + 2.0 * (d * d + e * e + f * f)) / 6.0)
    if p <= 0.0 or q <= 0.0:
        return 0.0, 0.0, 0.0, np.nan
    det = aq * (bq * cq - e * e) - d * (d * cq - e * f) + f * (d * e - bq * f)  # det(C − qI)
    phi = np.arccos(min(max(det / (2.0 * p**3), -1.0), 1.0)) / 3.0
    lam = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    a0, b0, c0 = a - lam, b - lam, c - lam
    # cross products of the rows (a0, d, f), (d, b0, e), (f, e, c0) of C − λ_min I
    x, y, z = d * e - f * b0, f * d - a0 * e, a0 * b0 - d * d
    n = x * x + y * y + z * z
    x2, y2, z2 = d * c0 - f * e, f * f - a0 * c0, a0 * e - d * f
    n2 = x2 * x2 + y2 * y2 + z2 * z2
    if n2 > n:
        x, y, z, n = x2, y2, z2, n2
    x2, y2, z2 = b0 * c0 - e * e, e * f - d * c0, d * e - b0 * f
    n2 = x2 * x2 + y2 * y2 + z2 * z2
    if n2 > n:
        x, y, z, n = x2, y2, z2, n2
    if n <= 0.0:
        return 0.0, 0.0, 0.0, np.nan
    inv = 1.0 / np.sqrt(n)
    return x * inv, y * inv, z * inv, lam / (3.0 * q)


@numba.njit(cache=True, nogil=True)
def _pca_normals(sums: np.ndarray, pts: np.ndarray, valid: np.ndarray, min_count: float, max_variation: float,
                 normals: np.ndarray, planar: np.ndarray) -> None:
    """Fill ``normals`` (h, w, 3) and ``planar`` (h, w) from the window sums ``sums`` (10, h, w:
    count, Σx, Σy, Σz, Σxx, Σyy, Σzz, Σxy, Σyz, Σxz); normals face the camera (nᵀp < 0)."""
    h, w = valid.shape
    for i in range(h):
        for j in range(w):
            cnt = sums[0, i, j]
            if not valid[i, j] or cnt < min_count:
                continue
            mx, my, mz = sums[1, i, j] / cnt, sums[2, i, j] / cnt, sums[3, i, j] / cnt
            x, y, z, var = _smallest_eigenvector(
                sums[4, i, j] / cnt - mx * mx, sums[5, i, j] / cnt - my * my, sums[6, i, j] / cnt - mz * mz,
                sums[7, i, j] / cnt - mx * my, sums[8, i, j] / cnt - my * mz, sums[9, i, j] / cnt - mx * mz,
            )
            if not (var <= max_variation):  # NaN too
                continue
            if x * pts[i, j, 0] + y * pts[i, j, 1] + z * pts[i, j, 2] > 0:
                x, y, z = -x, -y, -z
            normals[i, j, 0], normals[i, j, 1], normals[i, j, 2] = x, y, z
            planar[i, j] = True


def grid_cloud(
    frame: Frame, stride: int = 4, window: int = 5, max_range: float = 8.0, max_variation: float = 0.01
) -> GridCloud:
    """The organised cloud of ``frame`` at every ``stride``-th pixel with PCA normals over
    ``window``×``window`` grid neighbours; a normal needs ≥ 60 % valid neighbours and a surface
    variation λ_min/(λ1+λ2+λ3) ≤ ``max_variation`` (planar patch)."""
    pts, valid, pixels = _frame_points(frame, stride, max_range)
    x, y, z = (np.ascontiguousarray(pts[..., i]) for i in range(3))
    layers = (valid.astype(np.float64), x, y, z, x * x, y * y, z * z, x * y, y * z, x * z)
    # window sums of the ten layers (box filter, zero outside the image)
    sums = np.empty((10,) + valid.shape)
    for k, layer in enumerate(layers):
        cv2.boxFilter(layer, cv2.CV_64F, (window, window), dst=sums[k], normalize=False, borderType=cv2.BORDER_CONSTANT)
    normals = np.zeros_like(pts)
    planar = np.zeros_like(valid)
    _pca_normals(sums, pts, valid, 0.6 * window * window, max_variation, normals, planar)
    return GridCloud(points=pts, valid=valid, normals=normals, planar=planar, pixels=pixels)
