"""SR4000 frame geometry shared by the live ``sr4000`` sensor and the ``recording`` sensor's SR4000
formats.

Axes. libMesaSR's ``SR_CoordTrf*`` (and the MESA software's "Calibrated xVector / yVector /
Distance" export) give X, Y, Z in MESA's camera frame: Z along the optical axis (forward), and, on
the pixel grid as delivered (row 0 first, column 0 first), X *decreasing* with the column index
and Y *decreasing* with the row index — i.e. X points left and Y up in the image. Checked on the
VCU SR4000 frames (``../shared/data/sr4000_vcu_samples``): corr(X/Z, column) = −0.998,
corr(Y/Z, row) = −0.998 on all 18 frames. navaid's camera frame is OpenCV's (x right, y down,
z forward), so

    x_cv = −X,   y_cv = −Y,   z_cv = Z

a rotation of 180° about the optical axis (proper, handedness kept).

Intrinsics. The SR4000's X/Y/Z are per-pixel measurements (MESA's factory calibration, lens
distortion included), so ``Frame.points`` is authoritative. ``Frame.intrinsics`` is the pinhole
fitted by least squares to the valid points of the first frame (u = fx·x/z + cx,
v = fy·y/z + cy); on the VCU frames fx ≈ fy ≈ 224 px, (cx, cy) ≈ (88–91, 71.5) — the datasheet's
43.6° × 34.6° field of view gives 220 px. When no frame has enough valid points the datasheet
pinhole is used.

Validity. A pixel is valid when Z is finite and at least ``MIN_RANGE_M`` (the SR4000's 0.1 m
minimum detection range; the export writes ~0.002 m for pixels it could not measure); invalid
pixels get depth 0 and points (0, 0, 0).
"""

from __future__ import annotations

import math
import time

import numpy as np

from navaid import Frame, Intrinsics

__all__ = [
    "WIDTH",
    "HEIGHT",
    "MIN_RANGE_M",
    "DATASHEET_INTRINSICS",
    "mesa_to_opencv",
    "valid_mask",
    "fit_intrinsics",
    "make_frame",
]

WIDTH, HEIGHT = 176, 144
MIN_RANGE_M = 0.1
#: Pinhole of the SR4000 datasheet's 43.6° × 34.6° field of view.
DATASHEET_INTRINSICS = Intrinsics(
    WIDTH,
    HEIGHT,
    WIDTH / 2 / math.tan(math.radians(43.6) / 2),
    HEIGHT / 2 / math.tan(math.radians(34.6) / 2),
    (WIDTH - 1) / 2,
    (HEIGHT - 1) / 2,
)
_MIN_FIT_POINTS = 500


def mesa_to_opencv(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """H×W×3 float32 OpenCV-frame points from MESA's X (left), Y (up), Z (forward) planes (m)."""
    return np.stack([-x, -y, z], axis=-1).astype(np.float32, copy=False)


def valid_mask(points: np.ndarray) -> np.ndarray:
    z = points[..., 2]
    return np.isfinite(points).all(axis=-1) & (z >= MIN_RANGE_M)


def fit_intrinsics(points: np.ndarray) -> Intrinsics | None:
    """Least-squares pinhole of OpenCV-frame ``points`` (H×W×3) on their pixel grid, or None when
    fewer than 500 pixels are valid."""
    h, w = points.shape[:2]
    ok = valid_mask(points)
    if int(ok.sum()) < _MIN_FIT_POINTS:
        return None
    v, u = np.nonzero(ok)
    p = points[ok].astype(np.float64)
    a, b = p[:, 0] / p[:, 2], p[:, 1] / p[:, 2]
    fx, cx = np.linalg.lstsq(np.stack([a, np.ones_like(a)], 1), u.astype(np.float64), rcond=None)[0]
    fy, cy = np.linalg.lstsq(np.stack([b, np.ones_like(b)], 1), v.astype(np.float64), rcond=None)[0]
    if not (fx > 0 and fy > 0):
        return None
    return Intrinsics(w, h, float(fx), float(fy), float(cx), float(cy))


def make_frame(
    index: int,
    timestamp: float,
    points: np.ndarray,
    amplitude: np.ndarray,
    confidence: np.ndarray,
    intrinsics: Intrinsics,
    min_confidence: float = 0.0,
) -> Frame:
    """A Frame from OpenCV-frame ``points`` (m), ``amplitude`` (raw units) and ``confidence`` in
    [0, 1]; pixels that are invalid or below ``min_confidence`` get depth 0 and zero points."""
    ok = valid_mask(points) & (confidence >= min_confidence)
    points = np.where(ok[..., None], points, 0.0).astype(np.float32)
    return Frame(
        index=index,
        timestamp=timestamp,
        receive_time=time.time(),
        intrinsics=intrinsics,
        depth=points[..., 2].copy(),
        points=points,
        amplitude=amplitude.astype(np.float32, copy=False),
        confidence=confidence.astype(np.float32, copy=False),
    )
