"""Coarse-to-fine image pyramids of intensity and inverse depth.

Level 0 is the input resolution; each further level halves it by 2×2 block averaging, so a
pixel centre u at one level sits at (u + 0.5)/2 − 0.5 at the next (the convention of
:meth:`navaid.Intrinsics.scaled`). Intensity is averaged over the block; inverse depth
ρ = 1/Z (1/m) is averaged over the block's valid pixels, and a block whose valid inverse depths
differ by more than ``edge_ratio`` of their mean (a depth discontinuity) is marked invalid instead
of blending foreground and background.

The inverse depth is what the geometric residual compares (Gutiérrez-Gómez et al. 2015): the
Kinect-type sensors' depth noise grows as Z², so the noise of ρ is nearly independent of depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from navaid import Intrinsics

__all__ = ["Level", "build_pyramid", "inverse_depth", "Undistorter", "level_count"]


@dataclass(frozen=True)
class Level:
    """One pyramid level: ``gray`` (H×W float32 intensity in [0, 1]), ``inv_depth`` (H×W float32,
    1/m, 0 = invalid) and the pinhole ``intrinsics`` of that resolution."""

    gray: np.ndarray
    inv_depth: np.ndarray
    intrinsics: Intrinsics


def level_count(width: int, height: int, coarsest_min_side: int = 20, max_levels: int = 5) -> int:
    """Number of levels so that the coarsest image's shorter side is still ≥ ``coarsest_min_side`` px
    (640×480 → 5 levels down to 40×30, 176×144 → 3 levels down to 44×36)."""
    n, side = 1, min(width, height)
    while n < max_levels and side % 2 == 0 and side // 2 >= coarsest_min_side:
        side //= 2
        n += 1
    return n


def inverse_depth(depth: np.ndarray, depth_min: float, depth_max: float) -> np.ndarray:
    """ρ = 1/Z (1/m) where depth_min < Z < depth_max (m), 0 elsewhere; H×W float32."""
    depth = np.asarray(depth, dtype=np.float32)
    valid = (depth > depth_min) & (depth < depth_max)
    out = np.zeros_like(depth)
    np.divide(1.0, depth, out=out, where=valid)
    return out


@numba.njit(cache=True, nogil=True)
def _halve_inverse_depth(rho: np.ndarray, edge_ratio: float) -> np.ndarray:
    h, w = rho.shape[0] // 2, rho.shape[1] // 2
    out = np.zeros((h, w), np.float32)
    for y in range(h):
        for x in range(w):
            total = 0.0
            count = 0
            lo = 1e30
            hi = 0.0
            for dy in range(2):
                for dx in range(2):
                    v = rho[2 * y + dy, 2 * x + dx]
                    if v > 0.0:
                        total += v
                        count += 1
                        lo = min(lo, v)
                        hi = max(hi, v)
            if count >= 2:
                mean = total / count
                if hi - lo <= edge_ratio * mean:
                    out[y, x] = mean
    return out


def build_pyramid(gray: np.ndarray, inv_depth: np.ndarray, intrinsics: Intrinsics, levels: int, edge_ratio: float = 0.1) -> list[Level]:
    """``levels`` levels, finest first, from a float32 intensity image and an inverse-depth image
    of the same size (see the module docstring for the downsampling rules)."""
    pyramid = [Level(np.ascontiguousarray(gray, dtype=np.float32), np.ascontiguousarray(inv_depth, dtype=np.float32), intrinsics)]
    for _ in range(levels - 1):
        prev = pyramid[-1]
        h, w = prev.gray.shape
        g = cv2.resize(prev.gray, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        pyramid.append(Level(g, _halve_inverse_depth(prev.inv_depth, edge_ratio), prev.intrinsics.scaled(0.5)))
    return pyramid


class Undistorter:
    """Removes lens distortion (OpenCV's k1, k2, p1, p2, k3 model) from intensity and depth images,
    keeping the same camera matrix K, so the pinhole model holds exactly afterwards.

    Intensity is resampled bilinearly; depth by nearest neighbour (interpolating across a depth
    edge would invent surfaces). Pixels that map outside the source image become 0 (invalid depth).
    """

    def __init__(self, intrinsics: Intrinsics):
        self.intrinsics = intrinsics
        K = intrinsics.matrix
        size = (intrinsics.width, intrinsics.height)
        dist = np.asarray(intrinsics.distortion, dtype=np.float64)
        self._map_linear = cv2.initUndistortRectifyMap(K, dist, None, K, size, cv2.CV_16SC2)
        self._map_nearest = cv2.initUndistortRectifyMap(K, dist, None, K, size, cv2.CV_32FC1)

    @staticmethod
    def needed(intrinsics: Intrinsics) -> bool:
        """True when the intrinsics carry non-zero distortion coefficients."""
        return any(abs(c) > 0 for c in intrinsics.distortion)

    def gray(self, image: np.ndarray) -> np.ndarray:
        return cv2.remap(image, *self._map_linear, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def depth(self, image: np.ndarray) -> np.ndarray:
        return cv2.remap(image, *self._map_nearest, interpolation=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
