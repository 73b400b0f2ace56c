"""Organised point cloud and PCA normals from a depth image (camera frame, OpenCV axes, metres).

The cloud is sampled on a regular pixel grid (every ``stride``-th pixel) so that it stays organised:
the PCA normal of a point is computed from the points of the k×k grid window around it with box
filters (sums of x, y, z and their products), then the smallest eigenvector of each 3×3 covariance
in closed form (trigonometric solution of the characteristic cubic), vectorised over the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from navaid import Frame

__all__ = ["GridCloud", "grid_cloud", "smallest_eigenvectors"]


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


def smallest_eigenvectors(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, e: np.ndarray, f: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit eigenvector of the smallest eigenvalue and the surface variation λ_min / trace of the
    symmetric matrices [[a, d, f], [d, b, e], [f, e, c]] (arrays of one shape; closed form; NaN where
    a matrix is isotropic)."""
    q = (a + b + c) / 3.0
    aq, bq, cq = a - q, b - q, c - q
    p = np.sqrt((aq * aq + bq * bq + cq * cq + 2.0 * (d * d + e * e + f * f)) / 6.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # det(C − qI) / p³ / 2 = cos(3φ)
        det = aq * (bq * cq - e * e) - d * (d * cq - e * f) + f * (d * e - bq * f)
        phi = np.arccos(np.clip(det / (2.0 * p**3), -1.0, 1.0)) / 3.0
        lam = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
        a0, b0, c0 = a - lam, b - lam, c - lam
        # cross products of the rows (a0, d, f), (d, b0, e), (f, e, c0) of C − λ_min I
        x01, y01, z01 = d * e - f * b0, f * d - a0 * e, a0 * b0 - d * d
        x02, y02, z02 = d * c0 - f * e, f * f - a0 * c0, a0 * e - d * f
        x12, y12, z12 = b0 * c0 - e * e, e * f - d * c0, d * e - b0 * f
        n01 = x01 * x01 + y01 * y01 + z01 * z01
        n02 = x02 * x02 + y02 * y02 + z02 * z02
        n12 = x12 * x12 + y12 * y12 + z12 * z12
        use02 = n02 > n01
        x, y, z, n = (np.where(use02, x02, x01), np.where(use02, y02, y01),
                      np.where(use02, z02, z01), np.maximum(n01, n02))
        use12 = n12 > n
        x, y, z, n = np.where(use12, x12, x), np.where(use12, y12, y), np.where(use12, z12, z), np.maximum(n, n12)
        inv = 1.0 / np.sqrt(n)
        vec = np.stack([x * inv, y * inv, z * inv], axis=-1)
        variation = lam / (3.0 * q)
    return vec, variation


def grid_cloud(
    frame: Frame, stride: int = 4, window: int = 5, max_range: float = 8.0, max_variation: float = 0.01
) -> GridCloud:
    """The organised cloud of ``frame`` at every ``stride``-th pixel with PCA normals over
    ``window``×``window`` grid neighbours; a normal needs ≥ 60 % valid neighbours and a surface
    variation λ_min/(λ1+λ2+λ3) ≤ ``max_variation`` (planar patch)."""
    pts, valid, pixels = _frame_points(frame, stride, max_range)
    m = valid.astype(np.float64)
    ksize = (window, window)

    def box(x: np.ndarray) -> np.ndarray:
        return cv2.boxFilter(x, cv2.CV_64F, ksize, normalize=False, borderType=cv2.BORDER_CONSTANT)

    n = box(m)
    enough = n >= 0.6 * window * window
    candidates = valid & enough
    count = n[candidates]
    sums = [box(x)[candidates] / count for x in (pts[..., 0], pts[..., 1], pts[..., 2])]

    def central(i: int, j: int) -> np.ndarray:
        return box(pts[..., i] * pts[..., j])[candidates] / count - sums[i] * sums[j]

    vec, variation = smallest_eigenvectors(
        central(0, 0), central(1, 1), central(2, 2), central(0, 1), central(1, 2), central(0, 2)
    )
    ok = np.isfinite(variation) & (variation <= max_variation) & np.isfinite(vec).all(axis=-1)
    normals = np.zeros_like(pts)
    planar = np.zeros_like(valid)
    normals[candidates] = np.where(ok[:, None], vec, 0.0)
    planar[candidates] = ok
    facing = np.einsum("ijk,ijk->ij", normals, pts) > 0
    normals[facing] *= -1.0
    return GridCloud(points=pts, valid=valid, normals=normals, planar=planar, pixels=pixels)
