"""SIFT features with 3D coordinates, and Lowe's ratio-test matching (CRC paper §IV.A, VRO).

Features are detected with OpenCV's SIFT (Lowe 2004) on the filtered intensity image. Images
wider than ``max_width`` pixels are first reduced by an integer factor (a speed choice: OpenCV's
SIFT doubles its input for the first octave, so a 640×480 image reduced to 320×240 still has its
finest octave at full resolution); keypoint coordinates are scaled back to full-resolution pixels.

SIFT runs with the view's validity mask (eroded by one pixel), so that features on invalid
pixels are dropped before their descriptors are computed, and keeps the ``max_features`` with the
strongest response (a speed choice: descriptors cost ~20 µs each, and 150–300 well-spread features
are plenty for a 3-point RANSAC). A feature is kept only when the 3D points of the 2×2 pixels
around its sub-pixel location are all valid (confident ToF pixels, or valid depth) and agree within ``edge_fraction`` of their range;
its 3D point is then the bilinear interpolation of those four. Features on depth edges or on
low-confidence pixels are thus discarded, as the paper requires.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from .view import View

__all__ = ["Features", "FeatureDetector", "feature_points", "ratio_matches"]

_CROSS = np.ones((3, 3), np.uint8)


@dataclass
class Features:
    """Features of one view: ``pixels`` (N, 2) float32 (u, v) full-resolution pixel coordinates,
    ``points`` (N, 3) float64 camera-frame 3D points (m), ``descriptors`` (N, 128) float32."""

    pixels: np.ndarray
    points: np.ndarray
    descriptors: np.ndarray

    def __len__(self) -> int:
        return len(self.pixels)


class FeatureDetector:
    """SIFT detection + 3D lookup; one instance per estimator (OpenCV objects are reused)."""

    def __init__(self, max_width: int = 320, contrast_threshold: float = 0.02, edge_fraction: float = 0.03, max_features: int = 0):
        self.max_width = max_width
        self.edge_fraction = edge_fraction
        self._sift = cv2.SIFT_create(nfeatures=max_features, contrastThreshold=contrast_threshold)

    def detect(self, view: View) -> Features:
        """The features of ``view`` (cached on it)."""
        cached = view.cache.get("features")
        if cached is not None:
            return cached
        gray = view.gray
        factor = max(1, int(np.ceil(gray.shape[1] / self.max_width)))
        small = cv2.resize(gray, (gray.shape[1] // factor, gray.shape[0] // factor), interpolation=cv2.INTER_AREA) if factor > 1 else gray
        mask = cv2.erode(view.valid.astype(np.uint8), _CROSS)
        if factor > 1:
            mask = cv2.resize(mask, (small.shape[1], small.shape[0]), interpolation=cv2.INTER_NEAREST)
        keypoints, descriptors = self._sift.detectAndCompute(small, mask)
        if not keypoints:
            features = Features(np.zeros((0, 2), np.float32), np.zeros((0, 3)), np.zeros((0, 128), np.float32))
        else:
            uv = np.array([k.pt for k in keypoints], dtype=np.float64)
            # pixel-centre convention: a small-image centre x maps to (x + 0.5)·factor − 0.5
            uv = (uv + 0.5) * factor - 0.5
            points, keep = feature_points(view, uv, self.edge_fraction)
            features = Features(uv[keep].astype(np.float32), points[keep], descriptors[keep].astype(np.float32))
        view.cache["features"] = features
        return features

def feature_points(view: View, uv: np.ndarray, edge_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear 3D points (N, 3) (m) of ``view`` at sub-pixel ``uv`` (N, 2) (u, v) and which of them
    are trustworthy (see :func:`_points_at`)."""
    return _points_at(view.rays, view.scale, view.valid, np.ascontiguousarray(uv, dtype=np.float64), float(edge_fraction))


@numba.njit(cache=True, nogil=True)
def _points_at(rays: np.ndarray, scale: np.ndarray, valid: np.ndarray, uv: np.ndarray, edge_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear 3D points (N, 3) (m) at sub-pixel ``uv`` (N, 2) from a view's ``rays`` · ``scale``
    and which of them are trustworthy: the 2×2 pixels around each are inside the image, valid,
    and their ranges differ by at most ``edge_fraction`` of the largest (compiled)."""
    h, w = valid.shape
    n = uv.shape[0]
    points = np.empty((n, 3))
    ok = np.empty(n, dtype=np.bool_)
    P = np.empty((4, 3))
    ranges = np.empty(4)
    for k in range(n):
        u0 = int(np.floor(uv[k, 0]))
        v0 = int(np.floor(uv[k, 1]))
        good = u0 >= 0 and v0 >= 0 and u0 + 1 < w and v0 + 1 < h
        u0 = min(max(u0, 0), w - 2)
        v0 = min(max(v0, 0), h - 2)
        fu = uv[k, 0] - u0
        fv = uv[k, 1] - v0
        for m in range(4):
            r = v0 + m // 2
            c = u0 + m % 2
            good = good and valid[r, c]
            for i in range(3):
                P[m, i] = np.float64(rays[r, c, i]) * np.float64(scale[r, c])
            ranges[m] = np.sqrt(P[m, 0] ** 2 + P[m, 1] ** 2 + P[m, 2] ** 2)
        ok[k] = good and ranges.max() - ranges.min() <= edge_fraction * ranges.max()
        for i in range(3):
            points[k, i] = P[0, i] * (1 - fu) * (1 - fv) + P[1, i] * fu * (1 - fv) + P[2, i] * (1 - fu) * fv + P[3, i] * fu * fv
    return points, ok


def ratio_matches(desc_a: np.ndarray, desc_b: np.ndarray, ratio: float = 0.8) -> np.ndarray:
    """(M, 2) index pairs (i in a, j in b) whose nearest neighbour in b (Euclidean descriptor
    distance, exhaustive) is closer than ``ratio`` times the second nearest (Lowe's ratio test);
    each j is used at most once (the closest match wins)."""
    if len(desc_a) < 1 or len(desc_b) < 2:
        return np.zeros((0, 2), dtype=int)
    # ‖a‖² is the same for every j of a row: it is added only to the two distances kept
    d2 = (desc_b * desc_b).sum(1)[None, :] - 2.0 * (desc_a @ desc_b.T)
    return _ratio_test(d2, (desc_a * desc_a).sum(1), np.float32(ratio * ratio))


@numba.njit(cache=True, nogil=True)
def _ratio_test(d2: np.ndarray, norm_a: np.ndarray, ratio2: np.float32) -> np.ndarray:
    """The pairs of :func:`ratio_matches` from the squared distances less ‖a‖², ``d2`` (A, B)
    float32, and ‖a‖² (A,) (compiled, GIL released; float32 as the distances are)."""
    A, B = d2.shape
    nearest = np.empty(A, dtype=np.int64)
    d1 = np.empty(A, dtype=np.float32)
    good = np.zeros(A, dtype=np.bool_)
    zero = np.float32(0.0)
    for i in range(A):
        j1 = 0
        for j in range(1, B):
            if d2[i, j] < d2[i, j1]:
                j1 = j
        second = np.float32(np.inf)
        for j in range(B):
            if j != j1 and d2[i, j] < second:
                second = d2[i, j]
        nearest[i] = j1
        d1[i] = max(d2[i, j1] + norm_a[i], zero)
        good[i] = d1[i] < ratio2 * max(second + norm_a[i], zero)
    # each j at most once: the closest match wins (the lowest i among equals)
    owner = np.full(B, -1, dtype=np.int64)
    for i in range(A):
        if good[i]:
            j = nearest[i]
            if owner[j] < 0 or d1[i] < d1[owner[j]]:
                owner[j] = i
    count = 0
    for i in range(A):
        count += good[i] and owner[nearest[i]] == i
    pairs = np.empty((count, 2), dtype=np.int64)
    m = 0
    for i in range(A):
        if good[i] and owner[nearest[i]] == i:
            pairs[m, 0] = i
            pairs[m, 1] = nearest[i]
            m += 1
    return pairs
