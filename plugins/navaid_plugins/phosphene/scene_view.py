"""What the modes need to know about one state, computed once per frame.

:class:`SceneView` gathers, for the phosphene camera and one :class:`~navaid.State`: the phosphene
rays in the absolute frame (Plücker, §2), the floor plane in the camera and absolute frames
(planes move with T⁻ᵀ), the free-space polygon, obstacles and the heading; anything the state
lacks is None.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from navaid import Intrinsics, State

from .plucker import rays_hitting_polygon, transform_plane
from .virtual_camera import PhospheneCamera

__all__ = ["SceneView", "HEAD_CLEARANCE_M"]

#: obstacles end this far above the camera (m): higher points are ceiling (paper §3.3).
HEAD_CLEARANCE_M = 0.5


@dataclass
class SceneView:
    state: State
    camera: PhospheneCamera

    @property
    def T_abs_camera(self) -> np.ndarray | None:
        return self.state.world_from_camera

    @property
    def floor_plane_camera(self) -> np.ndarray | None:
        """(4,) floor plane n·X + d = 0 in the camera frame, n up, or None."""
        floor = self.state.floor
        return None if floor is None else np.asarray(floor.plane_camera, dtype=np.float64)

    @cached_property
    def floor_plane_abs(self) -> np.ndarray | None:
        """(4,) floor plane in the absolute frame: T_abs_camera⁻ᵀ applied to the camera plane."""
        if self.floor_plane_camera is None or self.T_abs_camera is None:
            return None
        return transform_plane(self.T_abs_camera, self.floor_plane_camera)

    @cached_property
    def camera_centre_abs(self) -> np.ndarray | None:
        return None if self.T_abs_camera is None else self.T_abs_camera[:3, 3].copy()

    @cached_property
    def rays_abs(self) -> np.ndarray | None:
        """(N, 6) phosphene rays in the absolute frame (G(T_abs_camera) of the camera rays)."""
        return None if self.T_abs_camera is None else self.camera.rays_plucker(self.T_abs_camera)

    @cached_property
    def camera_height_m(self) -> float | None:
        """Height of the camera above the floor (m): the camera plane's d (|n| = 1)."""
        plane = self.floor_plane_camera
        return None if plane is None else float(plane[3] / np.linalg.norm(plane[:3]))

    @property
    def polygon_abs(self) -> np.ndarray | None:
        fs = self.state.free_space
        if fs is None or fs.polygon_abs is None or len(fs.polygon_abs) < 3:
            return None
        return np.asarray(fs.polygon_abs, dtype=np.float64)

    @cached_property
    def intensity_image(self) -> np.ndarray | None:
        """H×W float32 intensity in [0, 1] (luminance of the colour image, else the frame's
        normalised amplitude), or None."""
        frame = self.state.frame
        if frame.color is not None:
            return cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY).astype(np.float32) / np.float32(255.0)
        return frame.gray

    @property
    def heading_abs(self) -> float:
        """Desired heading (rad, absolute frame): ``guidance`` when present, else the Manhattan
        x axis (0)."""
        g = self.state.guidance
        return float(g.heading) if g is not None else 0.0

    @cached_property
    def floor_hits(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(hit (N,) bool, points (N, 2) absolute x, y) of the phosphene rays that land inside the
        free-space polygon (Plücker polygon–ray test, §4.1), or None without the inputs."""
        if self.rays_abs is None or self.floor_plane_abs is None or self.polygon_abs is None:
            return None
        return rays_hitting_polygon(self.rays_abs, self.polygon_abs, self.floor_plane_abs)

    def non_floor_pixels(self, intrinsics: Intrinsics, floor_tolerance_m: float) -> np.ndarray | None:
        """(H, W) bool: valid depth pixels that are neither floor (within ``floor_tolerance_m`` of
        the floor plane) nor above the head (``HEAD_CLEARANCE_M`` over the camera, the paper's
        obstacle cut-off, §3.3); every valid pixel without a floor plane; None without depth."""
        depth = self.state.frame.depth
        if depth is None:
            return None
        valid = depth > 0
        plane = self.floor_plane_camera
        if plane is None:
            return valid
        a, b, c, d = (np.float32(v) for v in plane)  # float32 throughout: 640×480 per frame
        x = (np.arange(depth.shape[1], dtype=np.float32) - np.float32(intrinsics.cx)) / np.float32(intrinsics.fx)
        y = (np.arange(depth.shape[0], dtype=np.float32) - np.float32(intrinsics.cy)) / np.float32(intrinsics.fy)
        height = depth * ((a * x)[None, :] + (b * y + c)[:, None]) + d
        return valid & (height > floor_tolerance_m) & (height < self.camera_height_m + HEAD_CLEARANCE_M)
