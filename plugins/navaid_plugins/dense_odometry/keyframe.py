"""Keyframes: which pixels of a reference frame are tracked, and when to take a new reference.

Pixel selection bounds the cost of a frame: at each pyramid level at most ``max_points`` pixels
with valid inverse depth are kept. ``gradient_share`` of that budget goes to the pixels of highest
score s = |∇I| / mean|∇I| + |∇ρ| / mean|∇ρ| (intensity and inverse-depth gradient magnitudes,
each normalised by its mean over the valid pixels, so that both textured and geometric structure
is kept); the rest is spread evenly (every k-th) over the remaining valid pixels, which keeps the
geometric residual's support on smooth surfaces and avoids the bias of a selection made only of
edges. Coarse levels, which have fewer valid pixels than the budget, keep them all. On TUM
fr1/rpy this selection (half and half) beat both pure gradient and pure even selection.

The keyframe policy (the paper is silent on it; our choice): the current frame becomes the keyframe
when the tracked frame has drifted too far from it in view (``overlap``: fraction of the keyframe's
points still inside the image), in motion (rotation or translation since the keyframe), or in
residual quality (inlier ratio). Taking a keyframe costs one pixel selection (a few ms at 640×480).
"""

from __future__ import annotations

import math
from dataclasses import dataclass



import numba
import numpy as np

from .pyramid import Level
from .solver import Alignment, KeyLevel

__all__ = ["select_points", "make_keyframe", "KeyframePolicy"]


@numba.njit(cache=True, nogil=True)
def _select_pixels(gray, rho, border, max_points, gradient_share, edge_ratio):
    """(rows, cols) of the selected pixels, in raster order. A pixel is a candidate when its inverse
    depth is valid and, when ``edge_ratio`` > 0, the valid inverse depths of its 3×3 neighbourhood
    are within ``edge_ratio`` of one another (no discontinuity between two measured surfaces;
    pixels beside holes stay candidates). Every candidate is kept when they are at most
    ``max_points``; else the ``gradient_share`` × max_points of highest score (threshold from a
    1024-bin score histogram, ties of the threshold bin in raster order) and, for the rest of the
    budget, every k-th of the remaining valid pixels."""
    h, w = rho.shape
    score = np.zeros((h, w), np.float32)
    grad_d = np.zeros((h, w), np.float32)
    valid = np.zeros((h, w), np.bool_)
    sum_i = 0.0
    sum_d = 0.0
    count = 0
    for y in range(border, h - border):
        for x in range(border, w - border):
            if rho[y, x] <= 0.0:
                continue
            if edge_ratio > 0.0:
                lo = 1e30
                hi = 0.0
                for dy in range(-1, 2):
                    for dx in range(-1, 2):
                        v = rho[y + dy, x + dx]
                        if v > 0.0:
                            lo = min(lo, v)
                            hi = max(hi, v)
                if hi - lo > edge_ratio * lo:
                    continue
            valid[y, x] = True
            count += 1
            gx = 0.5 * (gray[y, x + 1] - gray[y, x - 1])
            gy = 0.5 * (gray[y + 1, x] - gray[y - 1, x])
            score[y, x] = math.sqrt(gx * gx + gy * gy)
            dx = 0.0
            dy = 0.0
            if rho[y, x - 1] > 0.0 and rho[y, x + 1] > 0.0:
                dx = 0.5 * (rho[y, x + 1] - rho[y, x - 1])
            if rho[y - 1, x] > 0.0 and rho[y + 1, x] > 0.0:
                dy = 0.5 * (rho[y + 1, x] - rho[y - 1, x])
            grad_d[y, x] = math.sqrt(dx * dx + dy * dy)
            sum_i += score[y, x]
            sum_d += grad_d[y, x]
    chosen = valid.copy()
    if count > max_points:
        chosen[:, :] = False
        n_grad = int(gradient_share * max_points)
        if n_grad > 0:
            inv_i = count / max(sum_i, 1e-12)
            inv_d = count / max(sum_d, 1e-12)
            top = 0.0
            for y in range(h):
                for x in range(w):
                    if valid[y, x]:
                        score[y, x] = score[y, x] * inv_i + grad_d[y, x] * inv_d
                        top = max(top, score[y, x])
            bins = 1024
            scale = (bins - 1) / max(top, 1e-12)
            histogram = np.zeros(bins, np.int64)
            for y in range(h):
                for x in range(w):
                    if valid[y, x]:
                        histogram[int(score[y, x] * scale)] += 1
            threshold = bins - 1
            above = histogram[threshold]
            while threshold > 0 and above + histogram[threshold - 1] <= n_grad:
                threshold -= 1
                above += histogram[threshold]
            ties = n_grad - above  # taken from the bin below the threshold
            for y in range(h):
                for x in range(w):
                    if valid[y, x]:
                        b = int(score[y, x] * scale)
                        if b >= threshold or (b == threshold - 1 and ties > 0):
                            if b < threshold:
                                ties -= 1
                            chosen[y, x] = True
                            n_grad -= 1
        n_rest = max_points - int(gradient_share * max_points)
        remaining = count - (int(gradient_share * max_points) - n_grad)
        if n_rest > 0 and remaining > 0:
            stride = max((remaining + n_rest - 1) // n_rest, 1)
            seen = 0
            for y in range(h):
                for x in range(w):
                    if valid[y, x] and not chosen[y, x]:
                        if seen % stride == 0 and n_rest > 0:
                            chosen[y, x] = True
                            n_rest -= 1
                        seen += 1
    return np.nonzero(chosen)


def select_points(level: Level, max_points: int, gradient_share: float = 0.5, edge_ratio: float = 0.1, border: int = 2) -> KeyLevel:
    """The keyframe's points at one level, back-projected (see the module docstring)."""
    ys, xs = _select_pixels(level.gray, level.inv_depth, border, max_points, gradient_share, edge_ratio)
    K = level.intrinsics
    z = 1.0 / level.inv_depth[ys, xs].astype(np.float64)
    points = np.empty((ys.size, 3))
    points[:, 0] = (xs - K.cx) / K.fx * z
    points[:, 1] = (ys - K.cy) / K.fy * z
    points[:, 2] = z
    return KeyLevel(points=points, gray=level.gray[ys, xs].astype(np.float64))


def make_keyframe(pyramid: list[Level], max_points: tuple[int, ...], gradient_share: float = 0.5, edge_ratio: float = 0.1) -> list[KeyLevel]:
    """Selected points of every level, finest first; ``max_points`` per level (finest first, the
    last entry repeats for coarser levels)."""
    return [select_points(level, max_points[min(i, len(max_points) - 1)], gradient_share, edge_ratio) for i, level in enumerate(pyramid)]


@dataclass(frozen=True)
class KeyframePolicy:
    """When the current frame becomes the keyframe.

    ``min_overlap``: fraction (0–1) of the keyframe's points that must still project into the image;
    ``max_rotation``: rotation since the keyframe (rad); ``max_translation``: (m);
    ``min_inlier_ratio``: fraction (0–1) of the keyframe's residuals within 3σ.
    """

    min_overlap: float = 0.8
    max_rotation: float = np.radians(2.0)
    max_translation: float = 0.08
    min_inlier_ratio: float = 0.5

    def reason_to_switch(self, alignment: Alignment) -> str:
        """Why the tracked frame should become the new keyframe ("" when it should not)."""
        T = alignment.T_cur_key
        angle = float(np.arccos(np.clip((np.trace(T[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)))
        if alignment.overlap < self.min_overlap:
            return "overlap"
        if angle > self.max_rotation:
            return "rotation"
        if float(np.linalg.norm(T[:3, 3])) > self.max_translation:
            return "translation"
        if alignment.inlier_ratio < self.min_inlier_ratio:
            return "residual"
        return ""
