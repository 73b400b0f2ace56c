"""The virtual phosphene camera (helmet paper §4, §5.2).

Phosphenes sample the scene through a virtual pinhole camera that shares the RGB-D camera's
centre and orientation but has its own focal length f (paper: 525, 400, 200 px): the map's field
spans ``width_px`` virtual pixels horizontally (640, the Xtion's width, by default; square pixels),
so f = 525 shows what the RGB-D camera sees and f = 200 a much wider view on the same phosphenes.

A phosphene at (x°, y°) of the map sits at virtual pixel u = cx + x°·s, v = cy − y°·s with
s = width_px / field_width° px per degree; its ray in the camera frame (OpenCV: x right, y down,
z forward) is ξ = ((u − cx)/f, (v − cy)/f, 1).
"""

from __future__ import annotations

import cv2
import numpy as np

from navaid import Intrinsics

from .phosphene_map import PhospheneMap
from .plucker import transform_lines

__all__ = ["PhospheneCamera", "ImageBoxes"]


class PhospheneCamera:
    """Rays of the phosphenes of ``phosphenes`` through a virtual camera of focal ``focal_px``.

    Attributes:
        normalised: (N, 2) normalised image coordinates ((u − cx)/f, (v − cy)/f) of each
            phosphene (unitless, x right, y down).
        rays_camera: (N, 3) ray directions ξ in the camera frame (z = 1, not unit).
        spacing_px: neighbouring phosphenes' distance in virtual pixels.
    """

    def __init__(self, phosphenes: PhospheneMap, focal_px: float = 525.0, width_px: float = 640.0):
        if focal_px <= 0 or width_px <= 0:
            raise ValueError("focal_px and width_px must be positive")
        self.focal_px = float(focal_px)
        self.px_per_deg = float(width_px) / phosphenes.field_deg[0]
        uv = phosphenes.positions_deg * np.array([self.px_per_deg, -self.px_per_deg])
        self.normalised = uv / self.focal_px
        self.rays_camera = np.column_stack([self.normalised, np.ones(len(uv))])
        self._rays_plucker_camera = np.column_stack([self.rays_camera, np.zeros_like(self.rays_camera)])
        self.spacing_px = phosphenes.spacing_deg * self.px_per_deg

    def __len__(self) -> int:
        return len(self.rays_camera)

    def rays_plucker(self, T_abs_camera: np.ndarray) -> np.ndarray:
        """(N, 6) Plücker rays (ξ, ξ̄) of the phosphenes in the absolute frame: the camera-frame
        rays through the origin, (ξ, 0), moved by G(T_abs_camera) (§2)."""
        return transform_lines(T_abs_camera, self._rays_plucker_camera)

    def boxes(self, intrinsics: Intrinsics) -> ImageBoxes:
        """The pixel box of the real camera's image that each phosphene covers."""
        return ImageBoxes(self, intrinsics)


class ImageBoxes:
    """Per-phosphene pixel boxes in the real camera's image, for image-based modes.

    Each phosphene covers the square of side one phosphene spacing (in the real image's pixels)
    centred where its ray meets the real image; :meth:`mean` averages an image over those boxes
    with integral images, so the cost is independent of the box size. Phosphenes whose box lies
    outside the image get ``valid`` False.
    """

    def __init__(self, camera: PhospheneCamera, intrinsics: Intrinsics):
        self.intrinsics = intrinsics
        u = intrinsics.fx * camera.normalised[:, 0] + intrinsics.cx
        v = intrinsics.fy * camera.normalised[:, 1] + intrinsics.cy
        half_x = max(0.5, 0.5 * camera.spacing_px / camera.focal_px * intrinsics.fx)
        half_y = max(0.5, 0.5 * camera.spacing_px / camera.focal_px * intrinsics.fy)
        W, H = intrinsics.width, intrinsics.height
        self.c0 = np.clip(np.floor(u - half_x + 0.5), 0, W).astype(np.int64)
        self.c1 = np.clip(np.floor(u + half_x + 0.5), 0, W).astype(np.int64)
        self.r0 = np.clip(np.floor(v - half_y + 0.5), 0, H).astype(np.int64)
        self.r1 = np.clip(np.floor(v + half_y + 0.5), 0, H).astype(np.int64)
        self.valid = (self.c1 > self.c0) & (self.r1 > self.r0)
        self.area = np.maximum((self.c1 - self.c0) * (self.r1 - self.r0), 1).astype(np.float64)
        self.side_px = float(min(2 * half_x, 2 * half_y))

    def sums(self, image: np.ndarray) -> np.ndarray:
        """(N,) sums of ``image`` (H×W, real; summed as float32 values in float64) over each box
        (0 for invalid boxes)."""
        integral = cv2.integral(np.ascontiguousarray(image, dtype=np.float32), sdepth=cv2.CV_64F)
        s = (
            integral[self.r1, self.c1]
            - integral[self.r0, self.c1]
            - integral[self.r1, self.c0]
            + integral[self.r0, self.c0]
        )
        return np.where(self.valid, s, 0.0)

    def mean(self, image: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """(N,) box means of ``image``; with ``weights`` (H×W, e.g. a validity mask) the weighted
        mean, NaN where a box holds no weight."""
        if weights is None:
            return self.sums(image) / self.area
        w = self.sums(weights)
        s = self.sums(image * weights)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(w > 0, s / np.where(w > 0, w, 1.0), np.nan)
