"""One camera view prepared for VRO-FICP: filtered intensity, filtered 3D points, validity.

CRC paper §IV.A: "a Gaussian filter is used to reduce the noises of the intensity and range data
and SIFT features with low confidence are discarded". Two inputs are handled:

* ToF (SR4000): ``amplitude`` (intensity), ``points`` (H×W×3 camera-frame XYZ, m) and
  ``confidence`` (in [0, 1]); a pixel is valid when its confidence reaches ``min_confidence``.
* RGB-D: ``color`` (its luminance is the intensity) and ``depth`` (m), back-projected along the
  undistorted pixel rays of :class:`~navaid.state.Intrinsics`; a pixel is valid when its depth is
  inside [``min_range_m``, ``max_range_m``] ("depth validity" plays the confidence map's role).

Range filtering (a choice; the paper names only "a Gaussian filter"): the radial range is smoothed
by a normalised Gaussian convolution over valid pixels (invalid pixels neither contribute nor are
filled), and each point moves along its own ray to the smoothed range. Where the smoothed range
differs from the measured one by more than ``edge_fraction`` of it, the pixel straddles a depth
edge and keeps its measured range, so that edges are not bent into ghost surfaces.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import cv2
import numpy as np

from navaid import Frame, Intrinsics, PluginError

__all__ = ["View", "ViewSettings", "build_view", "pixel_rays"]


@dataclass(frozen=True)
class ViewSettings:
    """How a frame becomes a :class:`View` (see the estimator's Config for the meanings)."""

    intensity_sigma_px: float = 1.0
    range_sigma_px: float = 1.0
    edge_fraction: float = 0.03
    min_confidence: float = 0.3
    min_range_m: float = 0.2
    max_range_m: float = 5.0


@dataclass
class View:
    """A frame ready for feature extraction and ICP.

    ``gray``: H×W uint8 filtered intensity; ``points``: H×W×3 float32 filtered camera-frame XYZ
    (m), zeros where invalid; ``valid``: H×W bool. ``cache`` holds what later steps compute once
    per view (features, the ICP target) so that a view reused as a keyframe is not recomputed.
    """

    index: int
    timestamp: float
    gray: np.ndarray
    points: np.ndarray
    valid: np.ndarray
    cache: dict[str, Any] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.gray.shape[:2]


@lru_cache(maxsize=8)
def pixel_rays(intrinsics: Intrinsics) -> np.ndarray:
    """H×W×3 float32 rays (x, y, 1) through every pixel centre, lens distortion removed, so that
    the camera-frame point of a pixel with depth z is z·ray."""
    h, w = intrinsics.height, intrinsics.width
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    if intrinsics.distortion:
        pix = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pix, intrinsics.matrix, np.asarray(intrinsics.distortion, np.float64))
        xy = norm.reshape(h, w, 2)
    else:
        xy = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy], axis=2)
    rays = np.concatenate([xy, np.ones((h, w, 1))], axis=2)
    rays = rays.astype(np.float32)
    rays.setflags(write=False)
    return rays


def _smooth_range(rng: np.ndarray, valid: np.ndarray, settings: ViewSettings) -> np.ndarray:
    if settings.range_sigma_px <= 0:
        return rng
    weight = valid.astype(np.float32)
    num = cv2.GaussianBlur(rng * weight, (0, 0), settings.range_sigma_px)
    den = cv2.GaussianBlur(weight, (0, 0), settings.range_sigma_px)
    smooth = np.where(den > 1e-3, num / np.maximum(den, 1e-3), rng)
    edge = np.abs(smooth - rng) > settings.edge_fraction * rng
    return np.where(valid & ~edge, smooth, rng).astype(np.float32)


def _intensity(frame: Frame, settings: ViewSettings) -> np.ndarray:
    gray = frame.gray
    if gray is None:
        raise PluginError("vro-ficp needs an intensity image: colour (RGB-D) or amplitude (ToF)")
    if settings.intensity_sigma_px > 0:
        gray = cv2.GaussianBlur(gray, (0, 0), settings.intensity_sigma_px)
    return np.clip(gray * 255.0 + 0.5, 0, 255).astype(np.uint8)


def build_view(frame: Frame, settings: ViewSettings) -> View:
    """The :class:`View` of a ToF frame (``points``) or of an RGB-D frame (``depth``)."""
    gray = _intensity(frame, settings)
    if frame.points is not None:
        xyz = np.asarray(frame.points, dtype=np.float32)
        rng = np.linalg.norm(xyz, axis=2)
        valid = (rng >= settings.min_range_m) & (rng <= settings.max_range_m)
        if frame.confidence is not None:
            valid &= np.asarray(frame.confidence) >= settings.min_confidence
        rays = xyz / np.where(rng > 0, rng, 1.0)[..., None]
        smooth = _smooth_range(np.where(valid, rng, 0.0).astype(np.float32), valid, settings)
        points = rays * smooth[..., None]
    elif frame.depth is not None:
        depth = np.asarray(frame.depth, dtype=np.float32)
        rays = pixel_rays(frame.intrinsics)
        if rays.shape[:2] != depth.shape:
            raise PluginError(
                f"depth is {depth.shape[1]}×{depth.shape[0]} but the intrinsics say "
                f"{frame.intrinsics.width}×{frame.intrinsics.height}"
            )
        valid = (depth >= settings.min_range_m) & (depth <= settings.max_range_m)
        smooth = _smooth_range(np.where(valid, depth, 0.0).astype(np.float32), valid, settings)
        points = rays * smooth[..., None]
    else:
        raise PluginError("vro-ficp needs 3D data: ToF points or a depth image")
    if gray.shape != valid.shape:
        raise PluginError(f"intensity {gray.shape} and range {valid.shape} images differ in size")
    points = np.where(valid[..., None], points, 0.0).astype(np.float32)
    return View(index=frame.index, timestamp=frame.timestamp, gray=gray, points=points, valid=valid)
