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
import numpy as np

from .view import View

__all__ = ["Features", "FeatureDetector", "ratio_matches"]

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
            points, keep = self._points_at(view, uv)
            features = Features(uv[keep].astype(np.float32), points[keep], descriptors[keep].astype(np.float32))
        view.cache["features"] = features
        return features

    def _points_at(self, view: View, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear 3D points at sub-pixel ``uv`` and which of them are trustworthy."""
        h, w = view.shape
        u0 = np.floor(uv[:, 0]).astype(int)
        v0 = np.floor(uv[:, 1]).astype(int)
        inside = (u0 >= 0) & (v0 >= 0) & (u0 + 1 < w) & (v0 + 1 < h)
        u0 = np.clip(u0, 0, w - 2)
        v0 = np.clip(v0, 0, h - 2)
        fu = (uv[:, 0] - u0)[:, None]
        fv = (uv[:, 1] - v0)[:, None]
        corners = [(v0, u0), (v0, u0 + 1), (v0 + 1, u0), (v0 + 1, u0 + 1)]
        P = [view.points_at(r, c) for r, c in corners]
        ok = inside.copy()
        for r, c in corners:
            ok &= view.valid[r, c]
        ranges = np.stack([np.linalg.norm(p, axis=1) for p in P], axis=1)
        spread = ranges.max(axis=1) - ranges.min(axis=1)
        ok &= spread <= self.edge_fraction * ranges.max(axis=1)
        points = (P[0] * (1 - fu) * (1 - fv) + P[1] * fu * (1 - fv) + P[2] * (1 - fu) * fv + P[3] * fu * fv)
        return points, ok


def ratio_matches(desc_a: np.ndarray, desc_b: np.ndarray, ratio: float = 0.8) -> np.ndarray:
    """(M, 2) index pairs (i in a, j in b) whose nearest neighbour in b (Euclidean descriptor
    distance, exhaustive) is closer than ``ratio`` times the second nearest (Lowe's ratio test);
    each j is used at most once (the closest match wins)."""
    if len(desc_a) < 1 or len(desc_b) < 2:
        return np.zeros((0, 2), dtype=int)
    # ‖a‖² is the same for every j of a row: it is added only to the two distances kept
    d2 = (desc_b * desc_b).sum(1)[None, :] - 2.0 * (desc_a @ desc_b.T)
    rows = np.arange(len(desc_a))
    nearest = d2.argmin(axis=1)
    first = d2[rows, nearest]
    d2[rows, nearest] = np.inf
    second = d2.min(axis=1)
    norm_a = (desc_a * desc_a).sum(1)
    d1 = np.maximum(first + norm_a, 0.0)
    dn2 = np.maximum(second + norm_a, 0.0)
    good = d1 < (ratio * ratio) * dn2
    i = rows[good]
    j = nearest[good]
    order = np.argsort(d1[good], kind="stable")
    _, keep = np.unique(j[order], return_index=True)
    sel = np.sort(order[keep])
    return np.stack([i[sel], j[sel]], axis=1)
