"""Modes that need only the sensor's images (they work without any scene plugin).

Each phosphene takes the mean over its pixel box in the real image (:class:`ImageBoxes`):

* ``grayscale``: mean intensity (the classic downsampling of SPV studies);
* ``depth``: mean valid depth, nearer = brighter (``min_range_m`` .. ``max_range_m``);
* ``augmented-depth``: the same without the floor's pixels (within ``floor_tolerance_m`` of the
  floor plane), so obstacles and trip hazards stand out against a dark floor (McCarthy et al.'s
  augmented depth); without a floor plane it equals ``depth``;
* ``canny-intensity`` / ``canny-depth``: OpenCV Canny edges of the 8-bit intensity, or of the depth
  mapped to 8 bits over the depth range (invalid pixels as far), after a Gaussian blur of σ = an
  eighth of a phosphene's box (our choice: texture finer than a phosphene is not an edge the
  user can use); a phosphene's brightness is the edge-pixel count in its box over the box side,
  so one edge crossing the box lights it fully.
"""

from __future__ import annotations

import cv2
import numpy as np

from .config import PhospheneConfig
from .intensity import distance_to_intensity
from .scene_view import SceneView
from .virtual_camera import ImageBoxes

__all__ = ["grayscale", "depth", "augmented_depth", "canny_intensity", "canny_depth"]


def _off(view: SceneView) -> np.ndarray:
    return np.zeros(len(view.camera))


def grayscale(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes | None) -> np.ndarray:
    gray = view.intensity_image
    if gray is None or boxes is None:
        return _off(view)
    return boxes.mean(gray)


def _depth_intensity(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes, mask: np.ndarray) -> np.ndarray:
    mean_depth = boxes.mean(view.state.frame.depth, mask.astype(np.float32))
    return distance_to_intensity(mean_depth, cfg.min_range_m, cfg.max_range_m, cfg.levels)


def depth(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes | None) -> np.ndarray:
    d = view.state.frame.depth
    if d is None or boxes is None:
        return _off(view)
    return _depth_intensity(view, cfg, boxes, d > 0)


def augmented_depth(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes | None) -> np.ndarray:
    d = view.state.frame.depth
    if d is None or boxes is None:
        return _off(view)
    valid = view.non_floor_pixels(boxes.intrinsics, cfg.floor_tolerance_m)
    return _depth_intensity(view, cfg, boxes, valid)


def _edge_intensity(image8: np.ndarray, cfg: PhospheneConfig, boxes: ImageBoxes) -> np.ndarray:
    smooth = cv2.GaussianBlur(image8, (0, 0), max(0.5, 0.125 * boxes.side_px))
    edges = cv2.Canny(smooth, cfg.canny_low, cfg.canny_high)
    counts = boxes.sums((edges > 0).astype(np.float32))
    return np.clip(counts / max(boxes.side_px, 1.0), 0.0, 1.0)


def canny_intensity(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes | None) -> np.ndarray:
    gray = view.intensity_image
    if gray is None or boxes is None:
        return _off(view)
    gray8 = np.clip(gray * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return _edge_intensity(gray8, cfg, boxes)


def canny_depth(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes | None) -> np.ndarray:
    d = view.state.frame.depth
    if d is None or boxes is None:
        return _off(view)
    span = cfg.max_range_m - cfg.min_range_m
    scaled = np.where(d > 0, (np.clip(d, cfg.min_range_m, cfg.max_range_m) - cfg.min_range_m) / span, 1.0)
    depth8 = (scaled * 255.0 + 0.5).astype(np.uint8)
    return _edge_intensity(depth8, cfg, boxes)
