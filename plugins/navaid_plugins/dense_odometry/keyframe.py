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
from .residuals import _FAST
from .solver import Alignment, KeyLevel

__all__ = ["select_points", "make_keyframe", "KeyframePolicy"]


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def _select_pixels(gray, rho, border, max_points, gradient_share, edge_ratio, fx, fy, cx, cy):
    """(points N×3 float64 back-projected in the keyframe camera frame (m), their intensities N)
    of the selected pixels, in raster order. A pixel is a candidate when its inverse depth is
    valid and, when ``edge_ratio`` > 0, the valid inverse depths of its 3×3 neighbourhood are
    within ``edge_ratio`` of one another (no discontinuity between two measured surfaces; pixels
    beside holes stay candidates). Every candidate is kept when they are at most ``max_points``;
    else the ``gradient_share`` × max_points of highest score (threshold from a 4096-bin
    histogram of the score over [0, an upper bound of its maximum], ties of the threshold bin in
    raster order) and, for the rest of the budget, every k-th of the remaining candidates.
    Three passes: candidates and gradients; score histogram; selection and back-projection."""
    h, w = rho.shape
    grad_i = np.zeros((h, w), np.float32)
    grad_d = np.zeros((h, w), np.float32)
    valid = np.zeros((h, w), np.bool_)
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
            gx = 0.5 * (gray[y, x + 1] - gray[y, x - 1])
            gy = 0.5 * (gray[y + 1, x] - gray[y - 1, x])
            gi = math.sqrt(gx * gx + gy * gy)
            dx = 0.0
            dy = 0.0
            if rho[y, x - 1] > 0.0 and rho[y, x + 1] > 0.0:
                dx = 0.5 * (rho[y, x + 1] - rho[y, x - 1])
            if rho[y - 1, x] > 0.0 and rho[y + 1, x] > 0.0:
                dy = 0.5 * (rho[y + 1, x] - rho[y - 1, x])
            gd = math.sqrt(dx * dx + dy * dy)
            grad_i[y, x] = gi
            grad_d[y, x] = gd
    # reductions apart from the loop above, so that they vectorise (invalid pixels hold 0)
    count = int(np.sum(valid))
    sum_i = float(np.sum(grad_i))
    sum_d = float(np.sum(grad_d))
    top_i = float(np.max(grad_i))
    top_d = float(np.max(grad_d))
    n_out = min(count, max_points)
    n_grad = int(gradient_share * max_points) if count > max_points else 0
    bins = 4096
    inv_i = count / max(sum_i, 1e-12)
    inv_d = count / max(sum_d, 1e-12)
    scale = (bins - 1) / max(top_i * inv_i + top_d * inv_d, 1e-12)
    threshold = bins
    ties = 0
    if n_grad > 0:
        histogram = np.zeros(bins, np.int64)
        for y in range(border, h - border):
            for x in range(border, w - border):
                if valid[y, x]:
                    histogram[int((grad_i[y, x] * inv_i + grad_d[y, x] * inv_d) * scale)] += 1
        threshold = bins - 1
        above = histogram[threshold]
        while threshold > 0 and above + histogram[threshold - 1] <= n_grad:
            threshold -= 1
            above += histogram[threshold]
        ties = n_grad - above  # taken from the bin below the threshold, in raster order
    n_rest = n_out - n_grad
    stride = max((count - n_grad + n_rest - 1) // max(n_rest, 1), 1)
    points = np.empty((n_out, 3))
    values = np.empty(n_out)
    k = 0
    seen = 0
    for y in range(border, h - border):
        for x in range(border, w - border):
            if not valid[y, x] or k >= n_out:
                continue
            take = count <= max_points
            if not take and n_grad > 0:
                b = int((grad_i[y, x] * inv_i + grad_d[y, x] * inv_d) * scale)
                if b >= threshold:
                    take = True
                elif b == threshold - 1 and ties > 0:
                    ties -= 1
                    take = True
            if not take and count > max_points:
                if seen % stride == 0 and n_rest > 0:
                    take = True
                    n_rest -= 1
                seen += 1
            if take:
                z = 1.0 / rho[y, x]
                points[k, 0] = (x - cx) / fx * z
                points[k, 1] = (y - cy) / fy * z
                points[k, 2] = z
                values[k] = gray[y, x]
                k += 1
    return points[:k], values[:k]


def select_points(level: Level, max_points: int, gradient_share: float = 0.5, edge_ratio: float = 0.1, border: int = 2) -> KeyLevel:
    """The keyframe's points at one level, back-projected (see the module docstring)."""
    K = level.intrinsics
    points, gray = _select_pixels(level.gray, level.inv_depth, border, max_points, gradient_share, edge_ratio, K.fx, K.fy, K.cx, K.cy)
    return KeyLevel(points=points, gray=gray)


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
