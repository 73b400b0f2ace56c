"""One camera view prepared for VRO-FICP: filtered intensity, filtered 3D points, validity.

CRC paper §IV.A: "a Gaussian filter is used to reduce the noises of the intensity and range data
and SIFT features with low confidence are discarded". Two inputs are handled:

* ToF (SR4000): ``amplitude`` (intensity), ``points`` (H×W×3 camera-frame XYZ, m) and
  ``confidence`` (in [0, 1]); a pixel is valid when its confidence reaches ``min_confidence``.
* RGB-D: ``color`` (its luminance is the intensity) and ``depth`` (m), back-projected along the
  undistorted pixel rays of :class:`~navaid.state.Intrinsics`; a pixel is valid when its depth is
  inside [``min_range_m``, ``max_range_m``] ("depth validity" plays the confidence map's role).
  ``max_range_m`` defaults to :data:`DEFAULT_MAX_RANGE_M` of the modality.

Range filtering (a choice; the paper names only "a Gaussian filter"): the range (ToF: radial
range; RGB-D: depth) is smoothed by a normalised Gaussian convolution over valid pixels (invalid
pixels neither contribute nor are filled), and each point moves along its own ray to the smoothed
range. Where the smoothed range
differs from the measured one by more than ``edge_fraction`` of it, the pixel straddles a depth
edge and keeps its measured range, so that edges are not bent into ghost surfaces.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import cv2
import numba
import numpy as np

from navaid import Frame, Intrinsics, PluginError

__all__ = ["View", "ViewSettings", "build_view", "pixel_rays"]


#: farthest range used when the settings give none: the SR4000's 5 m unambiguous range for ToF;
#: 3 m for RGB-D, beyond which structured-light depth noise (≈ 2.85·10⁻³·z² m, Khoshelham &
#: Elberink 2012) exceeds 2.5 cm.
DEFAULT_MAX_RANGE_M = {"tof": 5.0, "rgbd": 3.0}


@dataclass(frozen=True)
class ViewSettings:
    """How a frame becomes a :class:`View` (see the estimator's Config for the meanings)."""

    intensity_sigma_px: float = 1.0
    range_sigma_px: float = 1.0
    edge_fraction: float = 0.03
    min_confidence: float = 0.3
    min_range_m: float = 0.2
    max_range_m: float | None = None


@dataclass
class View:
    """A frame ready for feature extraction and ICP.

    ``gray``: H×W uint8 filtered intensity; ``rays``: H×W×3 float32 pixel rays and ``scale``:
    H×W float32 filtered range along them (RGB-D: rays with z = 1 and the depth; ToF: unit rays
    and the radial range), so that a pixel's camera-frame point (m) is ``rays · scale``; only
    the points a step needs are formed (by the feature and surface-sample kernels). ``valid``: H×W bool. ``cache`` holds
    what later steps compute once per view (features, surface samples), so that a view reused as
    a keyframe is not recomputed.
    """

    index: int
    timestamp: float
    gray: np.ndarray
    rays: np.ndarray
    scale: np.ndarray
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
    return _edge_preserving(rng, valid, num, den, np.float32(settings.edge_fraction))


@numba.njit(cache=True, nogil=True)
def _edge_preserving(rng: np.ndarray, valid: np.ndarray, num: np.ndarray, den: np.ndarray, edge_fraction: np.float32) -> np.ndarray:
    """The smoothed range num/den where the pixel is valid and the smoothing moved it by at most
    ``edge_fraction`` of its range, else the measured range (float32 throughout; compiled)."""
    out = np.empty_like(rng)
    floor = np.float32(1e-3)
    for i in range(rng.shape[0]):
        for j in range(rng.shape[1]):
            r = rng[i, j]
            smooth = num[i, j] / max(den[i, j], floor) if den[i, j] > floor else r
            out[i, j] = smooth if valid[i, j] and not abs(smooth - r) > edge_fraction * r else r
    return out


@numba.njit(cache=True, nogil=True)
def _tof_geometry(xyz: np.ndarray, confidence: np.ndarray, near: np.float32, far: np.float32, min_confidence):
    """(range, valid, rays) of a ToF point image ``xyz`` (H×W×3 float32, m): the radial range
    (0 where invalid), validity (range in [near, far] and confidence ≥ ``min_confidence``, of the
    confidence's dtype; an empty ``confidence`` means none) and unit rays (float32; compiled, one
    pass)."""
    h, w = xyz.shape[0], xyz.shape[1]
    rng = np.empty((h, w), np.float32)
    valid = np.empty((h, w), np.bool_)
    rays = np.empty((h, w, 3), np.float32)
    has_confidence = confidence.size > 0
    for i in range(h):
        for j in range(w):
            x, y, z = xyz[i, j, 0], xyz[i, j, 1], xyz[i, j, 2]
            r = np.sqrt(x * x + y * y + z * z)
            ok = r >= near and r <= far
            if has_confidence:
                ok = ok and confidence[i, j] >= min_confidence
            d = r if r > 0 else np.float32(1.0)
            rays[i, j, 0], rays[i, j, 1], rays[i, j, 2] = x / d, y / d, z / d
            valid[i, j] = ok
            rng[i, j] = r if ok else np.float32(0.0)
    return rng, valid, rays


def _intensity(frame: Frame, settings: ViewSettings) -> np.ndarray:
    if frame.color is not None:
        # the same luminance weights as Frame.gray, in uint8 (cheaper at 640×480)
        gray = cv2.cvtColor(np.ascontiguousarray(frame.color), cv2.COLOR_RGB2GRAY)
    elif frame.amplitude is not None:
        gray = np.clip(frame.gray * 255.0 + 0.5, 0, 255).astype(np.uint8)
    else:
        raise PluginError("vro-ficp needs an intensity image: colour (RGB-D) or amplitude (ToF)")
    if settings.intensity_sigma_px > 0:
        gray = cv2.GaussianBlur(gray, (0, 0), settings.intensity_sigma_px)
    return gray


def build_view(frame: Frame, settings: ViewSettings) -> View:
    """The :class:`View` of a ToF frame (``points``) or of an RGB-D frame (``depth``)."""
    gray = _intensity(frame, settings)
    if frame.points is not None:
        far = settings.max_range_m or DEFAULT_MAX_RANGE_M["tof"]
        confidence = np.zeros((0, 0), np.float32) if frame.confidence is None else np.asarray(frame.confidence)
        rng, valid, rays = _tof_geometry(
            np.ascontiguousarray(frame.points, dtype=np.float32), confidence,
            np.float32(settings.min_range_m), np.float32(far), confidence.dtype.type(settings.min_confidence),
        )
    elif frame.depth is not None:
        rng = np.asarray(frame.depth, dtype=np.float32)
        rays = pixel_rays(frame.intrinsics)
        if rays.shape[:2] != rng.shape:
            raise PluginError(
                f"depth is {rng.shape[1]}×{rng.shape[0]} but the intrinsics say "
                f"{frame.intrinsics.width}×{frame.intrinsics.height}"
            )
        far = settings.max_range_m or DEFAULT_MAX_RANGE_M["rgbd"]
        valid = (rng >= settings.min_range_m) & (rng <= far)
        rng = np.where(valid, rng, 0.0).astype(np.float32)
    else:
        raise PluginError("vro-ficp needs 3D data: ToF points or a depth image")
    if gray.shape != valid.shape:
        raise PluginError(f"intensity {gray.shape} and range {valid.shape} images differ in size")
    scale = _smooth_range(rng, valid, settings)
    return View(index=frame.index, timestamp=frame.timestamp, gray=gray, rays=rays, scale=scale, valid=valid)
