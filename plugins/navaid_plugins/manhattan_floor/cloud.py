"""Organised point cloud and local plane normals from a depth image (camera frame, OpenCV axes, m).

The cloud is sampled on a regular pixel grid (every ``stride``-th pixel) so that it stays organised.
The normal of a grid point is that of the plane fitted to the k×k grid window around it in
inverse-depth space: a plane n·X + d = 0 seen by a pinhole camera is the linear function
w = 1/z = a·x + b·y + c of the normalised image coordinates (x, y) = (X/Z, Y/Z), with
(a, b, c) = −n/d. Depth cameras measure with their error along the rays and the pixel coordinates
are exact, so a least-squares fit of w (errors in the dependent variable only) is unbiased, whereas
a PCA of the noisy 3D points is not (the noise along the rays tilts the smallest eigenvector away
from them: degrees on an oblique floor). For a structured-light camera (Kinect, Xtion) the noise of
w (∝ the disparity noise) is even the same at every depth. The window sums come from box filters,
the 3×3 solve per point from one numba loop over the grid (nogil).

A window is planar when the RMS of its fit's residuals, converted to metres along the ray
(z²·rms_w), is at most ``planar_rms_m`` + ``planar_rms_z2``·z² (the depth noise grows with z²):
depth edges and creases are rejected, a far, noisy but flat wall is not.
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
    (h, w, 3) unit local-plane normals facing the camera (0 where not planar); ``planar`` (h, w)
    bool where a normal is defined; ``pixels`` (h, w, 2) the (u, v) pixel of each grid point.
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
def _inverse_depth_layers(pts: np.ndarray, valid: np.ndarray, layers: np.ndarray) -> None:
    """Fill ``layers`` (10, h, w) with 1, x, y, w, xx, xy, yy, xw, yw, ww at the valid points
    (x = X/Z, y = Y/Z, w = 1/Z), 0 elsewhere."""
    h, wd = valid.shape
    for i in range(h):
        for j in range(wd):
            if not valid[i, j]:
                for k in range(10):
                    layers[k, i, j] = 0.0
                continue
            iz = 1.0 / pts[i, j, 2]
            x, y = pts[i, j, 0] * iz, pts[i, j, 1] * iz
            layers[0, i, j] = 1.0
            layers[1, i, j] = x
            layers[2, i, j] = y
            layers[3, i, j] = iz
            layers[4, i, j] = x * x
            layers[5, i, j] = x * y
            layers[6, i, j] = y * y
            layers[7, i, j] = x * iz
            layers[8, i, j] = y * iz
            layers[9, i, j] = iz * iz


@numba.njit(cache=True, nogil=True)
def _local_planes(sums: np.ndarray, pts: np.ndarray, valid: np.ndarray, min_count: float, rms_m: float, rms_z2: float,
                  normals: np.ndarray, planar: np.ndarray) -> None:
    """Fill ``normals`` (h, w, 3) and ``planar`` (h, w) from the window sums ``sums`` (10, h, w,
    see :func:`_inverse_depth_layers`): the least-squares plane w = a·x + b·y + c of each window,
    its normal −(a, b, c)/‖·‖ (facing the camera), kept when the residual RMS along the ray
    z²·rms_w ≤ ``rms_m`` + ``rms_z2``·z²."""
    h, wd = valid.shape
    for i in range(h):
        for j in range(wd):
            cnt = sums[0, i, j]
            if not valid[i, j] or cnt < min_count:
                continue
            inv = 1.0 / cnt
            mx, my, mw = sums[1, i, j] * inv, sums[2, i, j] * inv, sums[3, i, j] * inv
            sxx = sums[4, i, j] * inv - mx * mx
            sxy = sums[5, i, j] * inv - mx * my
            syy = sums[6, i, j] * inv - my * my
            sxw = sums[7, i, j] * inv - mx * mw
            syw = sums[8, i, j] * inv - my * mw
            sww = sums[9, i, j] * inv - mw * mw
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
    """The organised cloud of ``frame`` at every ``stride``-th pixel with inverse-depth plane
    normals over ``window``×``window`` grid neighbours; a normal needs ≥ 60 % valid neighbours and
    a residual RMS ≤ ``planar_rms_m`` + ``planar_rms_z2``·z² (m) along the ray."""
    pts, valid, pixels = _frame_points(frame, stride, max_range)
    layers = np.empty((10,) + valid.shape)
    _inverse_depth_layers(pts, valid, layers)
    sums = np.empty_like(layers)
    for k in range(10):  # window sums (box filter, zero outside the image)
        cv2.boxFilter(layers[k], cv2.CV_64F, (window, window), dst=sums[k], normalize=False, borderType=cv2.BORDER_CONSTANT)
    normals = np.zeros_like(pts)
    planar = np.zeros_like(valid)
    _local_planes(sums, pts, valid, 0.6 * window * window, planar_rms_m, planar_rms_z2, normals, planar)
    return GridCloud(points=pts, valid=valid, normals=normals, planar=planar, pixels=pixels)
