"""Range data of the last N frames registered with the estimated poses (Ye et al. 2016 §V: the
recogniser works on the registered map of the recent frames).

The recogniser is organised-cloud based (:mod:`.cloud`), so the registered frames are rendered
into one *virtual* organised frame: a pinhole camera at the current camera's pose with the
current grid's focal lengths, widened by ``margin_px`` grid pixels on every side (the map extends
beyond the current field of view: a box or a door jamb seen a moment ago stays in view). Every
valid point of each of the last N frames (grid-subsampled like :func:`.cloud.organised_cloud`) is
moved into the current camera frame with T_current⁻¹ · T_k (poses T_ref_camera in any common
reference frame: ``world_from_camera`` when provided, else the odometry ``pose``) and projected;
the nearest point wins each virtual pixel (a z-buffer), the current frame's points written last
so that they win ties. ToF amplitude and confidence travel with their points. Camera frame OpenCV,
metres.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numba
import numpy as np

from navaid import Frame, Intrinsics

from .cloud import MAX_Z_M, MIN_Z_M, _frame_points, grid_step

__all__ = ["FrameWindow"]


@dataclass
class _Stored:
    points: np.ndarray  # (h, w, 3) float32 camera frame, grid resolution
    amplitude: np.ndarray | None
    confidence: np.ndarray | None
    T: np.ndarray  # T_ref_camera


@numba.njit(cache=True, nogil=True)
def _splat(points, amplitude, confidence, M, fx, fy, cx, cy, zbuf, out_p, out_a, out_c):
    """Move the (h, w, 3) ``points`` by the 4×4 ``M`` (T_current_k) and write each into the
    virtual image (z-buffer ``zbuf``) with its amplitude and confidence."""
    h, w = points.shape[:2]
    H, W = zbuf.shape
    for v in range(h):
        for u in range(w):
            x, y, z = points[v, u, 0], points[v, u, 1], points[v, u, 2]
            if not (z > 0.0):
                continue
            X = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z + M[0, 3]
            Y = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z + M[1, 3]
            Z = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z + M[2, 3]
            if Z <= MIN_Z_M or Z >= MAX_Z_M:
                continue
            uu = int(np.floor(fx * X / Z + cx + 0.5))
            vv = int(np.floor(fy * Y / Z + cy + 0.5))
            if uu < 0 or uu >= W or vv < 0 or vv >= H or Z > zbuf[vv, uu]:
                continue
            zbuf[vv, uu] = Z
            out_p[vv, uu, 0] = X
            out_p[vv, uu, 1] = Y
            out_p[vv, uu, 2] = Z
            out_a[vv, uu] = amplitude[v, u]
            out_c[vv, uu] = confidence[v, u]


class FrameWindow:
    """The last ``n_frames`` frames and their poses, rendered into a virtual organised frame (see
    the module docstring); ``max_width`` is the recogniser's grid width bound (px)."""

    def __init__(self, n_frames: int, max_width: int = 176, margin_px: int = 24):
        self.frames: deque[_Stored] = deque(maxlen=n_frames)
        self.max_width = max_width
        self.margin_px = margin_px

    def register(self, frame: Frame, T_ref_camera: np.ndarray | None) -> Frame:
        """Add ``frame`` (pose ``T_ref_camera``; None = unknown: the window restarts with this
        frame) and return the virtual frame of the window seen from it."""
        step = grid_step(frame.intrinsics.width, self.max_width)
        pts = np.ascontiguousarray(_frame_points(frame)[::step, ::step], dtype=np.float32)
        pts = np.where(np.isfinite(pts).all(axis=-1, keepdims=True), pts, 0.0).astype(np.float32)
        sub = (lambda a: None if a is None else np.ascontiguousarray(np.asarray(a, np.float32)[::step, ::step]))
        if T_ref_camera is None:
            self.frames.clear()
            T = np.eye(4)
        else:
            T = np.asarray(T_ref_camera, float)
        self.frames.append(_Stored(pts, sub(frame.amplitude), sub(frame.confidence), T))
        if len(self.frames) == 1 and self.margin_px == 0:
            return frame
        k = frame.intrinsics
        m = self.margin_px
        h, w = pts.shape[:2]
        intr = Intrinsics(w + 2 * m, h + 2 * m, k.fx / step, k.fy / step, k.cx / step + m, k.cy / step + m)
        zbuf = np.full((intr.height, intr.width), np.inf, np.float32)
        out_p = np.zeros((intr.height, intr.width, 3), np.float32)
        out_a = np.zeros((intr.height, intr.width), np.float32)
        out_c = np.zeros((intr.height, intr.width), np.float32)
        T_cur_ref = np.linalg.inv(T)
        ones = np.ones((h, w), np.float32)
        for s in self.frames:  # oldest first, the current frame last: it wins ties
            _splat(s.points, ones if s.amplitude is None else s.amplitude, ones if s.confidence is None else s.confidence,
                   T_cur_ref @ s.T, intr.fx, intr.fy, intr.cx, intr.cy, zbuf, out_p, out_a, out_c)
        tof = frame.amplitude is not None and frame.confidence is not None
        return Frame(index=frame.index, timestamp=frame.timestamp, intrinsics=intr, receive_time=frame.receive_time,
                     depth=out_p[..., 2].copy(), points=out_p, amplitude=out_a if tof else None, confidence=out_c if tof else None,
                     imu=frame.imu)
