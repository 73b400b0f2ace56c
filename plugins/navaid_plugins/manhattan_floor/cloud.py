"""Organised point cloud and local plane normals from a depth image (camera frame, OpenCV axes, m).

The cloud is sampled on a regular pixel grid (every ``stride``-th pixel) so that it stays organised.
The normal of a grid point is that of the plane fitted to the k×k grid window around it in
inverse-depth space: a plane n·X + d = 0 seen by a pinhole camera is the linear function
w = 1/z = a·x + b·y + c of the normalised image coordinates (x, y) = (X/Z, Y/Z), with
(a, b, c) = −n/d. Depth cameras measure with their error along the rays and the pixel coordinates
are exact, so a least-squares fit of w (errors in the dependent variable only) is unbiased, whereas
a PCA of the noisy 3D points is not (the noise along the rays tilts the smallest eigenvector away
from them: degrees on an oblique floor). For a structured-light camera (Kinect, Xtion) the noise of
w (∝ the disparity noise) is even the same at every depth. All in numba passes over the grid
(nogil): the window sums from an integral image of the ten moments, then the 3×3 solve per point.

A window is planar when the RMS of its fit's residuals, converted to metres along the ray
(z²·rms_w), is at most ``planar_rms_m`` + ``planar_rms_z2``·z² (the depth noise grows with z²):
depth edges and creases are rejected, a far, noisy but flat wall is not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from navaid import Frame

__all__ = ["GridCloud", "grid_cloud"]


@dataclass
class GridCloud:
    """Points on a pixel grid.

    ``points`` (h, w, 3) camera-frame metres (0 where invalid); ``valid`` (h, w) bool; ``normals``
    (h, w, 3) unit local-plane normals facing the camera (0 where not planar); ``planar`` (h, w)
    bool where a normal is defined; ``valid_points`` (n, 3), ``planar_points`` and
    ``planar_normals`` (m, 3) the same compacted in row-major grid order.
    """

    points: np.ndarray
    valid: np.ndarray
    normals: np.ndarray
    planar: np.ndarray
    valid_points: np.ndarray
    planar_points: np.ndarray
    planar_normals: np.ndarray


@numba.njit(cache=True, nogil=True)
def _compact(pts: np.ndarray, normals: np.ndarray, valid: np.ndarray, planar: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid points, planar points, planar normals) as (n, 3) arrays, row-major grid order."""
    h, w = valid.shape
    nv, npl = 0, 0
    for i in range(h):
        for j in range(w):
            nv += valid[i, j]
            npl += planar[i, j]
    V, P, N = np.empty((nv, 3)), np.empty((npl, 3)), np.empty((npl, 3))
    a, b = 0, 0
    for i in range(h):
        for j in range(w):
            if valid[i, j]:
                for k in range(3):
                    V[a, k] = pts[i, j, k]
                a += 1
            if planar[i, j]:
                for k in range(3):
                    P[b, k] = pts[i, j, k]
                    N[b, k] = normals[i, j, k]
                b += 1
    return V, P, N


@numba.njit(cache=True, nogil=True)
def _depth_points(depth: np.ndarray, stride: int, fx: float, fy: float, cx: float, cy: float, max_range: float,
                  pts: np.ndarray, valid: np.ndarray) -> None:
    """Back-project every ``stride``-th pixel of ``depth`` (H, W, m along the optical axis) into
    ``pts`` (h, w, 3); ``valid`` where 0.05 m < z < ``max_range``."""
    h, w = valid.shape
    for i in range(h):
        v = i * stride
        for j in range(w):
            u = j * stride
            z = np.float64(depth[v, u])
            if z > 0.05 and z < max_range:
                pts[i, j, 0] = (u - cx) / fx * z
                pts[i, j, 1] = (v - cy) / fy * z
                pts[i, j, 2] = z
                valid[i, j] = True
            else:
                pts[i, j, 0] = pts[i, j, 1] = pts[i, j, 2] = 0.0
                valid[i, j] = False


@numba.njit(cache=True, nogil=True)
def _local_planes(pts: np.ndarray, valid: np.ndarray, radius: int, min_count: float, rms_m: float, rms_z2: float,
                  normals: np.ndarray, planar: np.ndarray) -> None:
    """Fill ``normals`` (h, w, 3) and ``planar`` (h, w): for each valid point the least-squares
    plane w = a·x + b·y + c of the valid points in its (2·radius + 1)² window (x = X/Z, y = Y/Z,
    w = 1/Z; sums from an integral image of 1, x, y, w, xx, xy, yy, xw, yw, ww), its normal
    −(a, b, c)/‖·‖ (facing the camera), kept when the window holds ``min_count`` points and the
    residual RMS along the ray z²·rms_w ≤ ``rms_m`` + ``rms_z2``·z²."""
    h, wd = valid.shape
    S = np.zeros((h + 1, wd + 1, 10))
    m = np.zeros(10)
    for i in range(h):
        for j in range(wd):
            if valid[i, j]:
                iz = 1.0 / pts[i, j, 2]
                x, y = pts[i, j, 0] * iz, pts[i, j, 1] * iz
                m[0], m[1], m[2], m[3] = 1.0, x, y, iz
                m[4], m[5], m[6], m[7], m[8], m[9] = x * x, x * y, y * y, x * iz, y * iz, iz * iz
            else:
                m[:] = 0.0
            for k in range(10):
                S[i + 1, j + 1, k] = m[k] + S[i, j + 1, k] + S[i + 1, j, k] - S[i, j, k]
    s = np.zeros(10)
    for i in range(h):
        i0, i1 = max(i - radius, 0), min(i + radius + 1, h)
        for j in range(wd):
            normals[i, j, 0] = normals[i, j, 1] = normals[i, j, 2] = 0.0
            planar[i, j] = False
            if not valid[i, j]:
                continue
            j0, j1 = max(j - radius, 0), min(j + radius + 1, wd)
            for k in range(10):
                s[k] = S[i1, j1, k] - S[i0, j1, k] - S[i1, j0, k] + S[i0, j0, k]
            cnt = s[0]
            if cnt < min_count:
                continue
            inv = 1.0 / cnt
            mx, my, mw = s[1] * inv, s[2] * inv, s[3] * inv
            sxx = s[4] * inv - mx * mx
            sxy = s[5] * inv - mx * my
            syy = s[6] * inv - my * my
            sxw = s[7] * inv - mx * mw
            syw = s[8] * inv - my * mw
            sww = s[9] * inv - mw * mw
            det = sxx * syy - sxy * sxy
            if det <= 1e-30:
                continue
            a = (syy * sxw - sxy * syw) / det
            b = (sxx * syw - sxy * sxw) / det
            c = mw - a * mx - b * my
            res = sww - a * sxw - b * syw  # residual variance of w
            z = pts[i, j, 2]
            tol = (rms_m + rms_z2 * z * z) / (z * z)
            if res > tol * tol:
                continue
            n = np.sqrt(a * a + b * b + c * c)
            if n <= 0.0:
                continue
            normals[i, j, 0], normals[i, j, 1], normals[i, j, 2] = -a / n, -b / n, -c / n
            planar[i, j] = True


def grid_cloud(
    frame: Frame, stride: int = 4, window: int = 5, max_range: float = 8.0, planar_rms_m: float = 0.005,
    planar_rms_z2: float = 0.005,
) -> GridCloud:
    """The organised cloud of ``frame`` (from ``frame.points`` when given, else back-projected
    depth) at every ``stride``-th pixel with inverse-depth plane normals over
    ``window``×``window`` grid neighbours; a normal needs ≥ 60 % valid neighbours and a residual
    RMS ≤ ``planar_rms_m`` + ``planar_rms_z2``·z² (m) along the ray."""
    if frame.points is not None:
        pts = np.ascontiguousarray(np.asarray(frame.points)[::stride, ::stride], dtype=np.float64)
        z = pts[..., 2]
        # every coordinate finite: one NaN would spread through the integral image
        valid = np.isfinite(pts).all(axis=-1) & (z > 0.05) & (z < max_range)
        pts[~valid] = 0.0
    else:
        depth = np.asarray(frame.depth)
        h, w = -(-depth.shape[0] // stride), -(-depth.shape[1] // stride)
        pts, valid = np.empty((h, w, 3)), np.empty((h, w), dtype=bool)
        k = frame.intrinsics
        _depth_points(depth, stride, k.fx, k.fy, k.cx, k.cy, max_range, pts, valid)
    normals = np.empty_like(pts)
    planar = np.empty_like(valid)
    _local_planes(pts, valid, window // 2, 0.6 * window * window, planar_rms_m, planar_rms_z2, normals, planar)
    V, P, N = _compact(pts, normals, valid, planar)
    return GridCloud(points=pts, valid=valid, normals=normals, planar=planar, valid_points=V, planar_points=P, planar_normals=N)
