"""Scene plugin ``manhattan-floor``: Manhattan orientation and floor plane (helmet paper §3.2–3.3).

Per frame it builds an organised grid cloud with PCA normals (:mod:`.cloud`), measures the floor
(:func:`.planes.fit_floor`), and, on a schedule or when the carried orientation drifts, re-estimates
the Manhattan directions from normals and LSD lines (:mod:`.manhattan`). Between re-estimations
the orientation is carried by the odometry as in the paper: R_{Abs,k} = R_{Abs,0}·R_{0,k} and
t_{Abs,k} = t_{0,k}, i.e. T_abs_camera = T_abs_odom · pose, where T_abs_odom is a rotation fixed at
the last re-estimation.

Fallbacks (``uses: pose``): without a pose the Manhattan directions are re-estimated every frame
with the previous frame's orientation as the prior (it picks the axes' labels), and the
translation of ``world_from_camera`` is zero (a camera-centred absolute frame). The floor is
measured every frame; when it is not visible, or a horizontal plane that disagrees with the carried
floor is seen for fewer than ``floor_switch_frames`` frames, the carried floor
(T_abs_cameraᵀ · plane_abs) is provided.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from navaid import Floor, PluginConfig, Scene, State, hookimpl

from .cloud import grid_cloud
from .manhattan import LineSet, detect_lines, fit_manhattan
from .planes import find_walls, fit_floor, plane_inlier_mask, rough_up
from .so3 import angle_between_rotations

__all__ = ["ManhattanFloor"]


class ManhattanFloorConfig(PluginConfig):
    stride: int = Field(4, ge=1, le=16, description="sample every stride-th depth pixel for the cloud (px at a 640-px-wide image, scaled with the width; 1–16)")
    normal_window: int = Field(5, ge=3, le=15, description="PCA normal window in grid points (odd, 3–15)")
    max_range_m: float = Field(8.0, gt=0.5, le=20.0, description="ignore depth beyond this (m, 0.5–20)")
    line_scale: float = Field(0.5, gt=0.1, le=1.0, description="resolution factor at which LSD runs (0.1–1)")
    min_line_px: float = Field(20.0, ge=5.0, description="shortest line segment kept (full-resolution px, ≥ 5)")
    lines_every: int = Field(10, ge=1, description="with a pose, re-estimate the Manhattan directions from lines every N frames, carrying them by the pose in between (frames, ≥ 1; without a pose: every frame)")
    drift_deg: float = Field(2.0, gt=0.0, le=20.0, description="re-estimate when the measured floor normal departs from the carried z_Abs by more than this (deg, 0–20)")
    assign_deg: float = Field(3.0, gt=0.1, le=10.0, description="line-to-vanishing-point assignment threshold on |d_opt| (deg, 0.1–10)")
    wall_normal_range_m: float = Field(3.5, gt=0.5, le=20.0, description="vertical-plane normals vote for the yaw only from points nearer than this (m, 0.5–20)")
    up_weight: float = Field(50.0, ge=0.0, description="weight of the floor normal in the so(3) optimisation, in 100-px lines (≥ 0)")
    wall_weight: float = Field(10.0, ge=0.0, description="weight of the wall normals in the so(3) optimisation, in 100-px lines (≥ 0)")
    floor_normal_deg: float = Field(15.0, gt=1.0, le=45.0, description="points whose PCA normal is within this of z_Abs are floor candidates (deg, 1–45)")
    floor_inlier_m: float = Field(0.02, gt=0.0, le=0.2, description="RANSAC inlier distance at zero depth (m, 0–0.2)")
    floor_inlier_z2: float = Field(0.004, ge=0.0, le=0.05, description="inlier distance growth with depth², (m/m², 0–0.05)")
    floor_switch_frames: int = Field(5, ge=1, description="frames a floor that disagrees with the carried one must persist before it replaces it (frames, ≥ 1)")
    seed: int = Field(0, description="random seed of the RANSAC steps")


class ManhattanFloor(Scene):
    """Manhattan absolute frame (``world_from_camera``), floor plane (``floor``) and Manhattan
    walls (``walls``, absolute frame) of each frame; see the module docstring for the method."""

    name = "manhattan-floor"
    Config = ManhattanFloorConfig
    needs = ("depth",)
    uses = ("pose", "color", "imu")
    provides = ("world_from_camera", "floor", "walls")

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self.rng = np.random.default_rng(self.config.seed)
        self.T_abs_odom: np.ndarray | None = None  # rotation fixed at the last re-estimation
        self.last_T: np.ndarray | None = None  # T_abs_camera of the previous frame
        self.plane_abs: np.ndarray | None = None  # floor in the absolute frame
        self.since_lines = 0
        self.disagree = 0
        self.stats = {"line_estimates": 0, "drift_reestimates": 0, "floor_carried": 0, "floor_missing": 0}

    # -- helpers -----------------------------------------------------------------------------
    def _gray(self, state: State) -> np.ndarray | None:
        color = state.frame.color
        if color is not None:
            return cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY)
        return state.frame.gray

    @staticmethod
    def _reference_up(state: State) -> np.ndarray:
        acc = [s.accel for s in state.frame.imu if s.accel is not None]
        if acc:
            a = np.mean(np.asarray(acc, dtype=np.float64), axis=0)
            if np.linalg.norm(a) > 1e-3:
                return a / np.linalg.norm(a)
        return np.array([0.0, -1.0, 0.0])

    def _predicted(self, pose: np.ndarray | None) -> np.ndarray | None:
        if pose is not None and self.T_abs_odom is not None:
            return self.T_abs_odom @ pose
        return None if self.last_T is None else self.last_T

    # -- per frame ---------------------------------------------------------------------------
    def process(self, state: State):
        frame = state.frame
        if frame.depth is None and frame.points is None:
            return None
        c = self.config
        stride = max(1, round(c.stride * frame.intrinsics.width / 640))
        cloud = grid_cloud(frame, stride, c.normal_window, c.max_range_m)
        pts = cloud.points[cloud.valid]
        if len(pts) < 50:
            return None
        P, N = cloud.points[cloud.planar], cloud.normals[cloud.planar]
        pose = state.pose
        T_pred = self._predicted(pose)
        prior = None if T_pred is None else T_pred[:3, :3].T  # R_cam_abs
        carried = None if (T_pred is None or self.plane_abs is None) else T_pred.T @ self.plane_abs

        up = rough_up(N, self._reference_up(state), None if prior is None else prior[:, 2], self.rng)
        fit = fit_floor(P, N, pts, up, self.rng, carried, c.floor_normal_deg, c.floor_inlier_m, c.floor_inlier_z2)
        floor_plane, inlier_ratio = self._choose_floor(fit, carried, pts)
        if floor_plane is not None:
            up = floor_plane[:3]

        drift = prior is not None and np.arccos(np.clip(up @ prior[:, 2], -1, 1)) > np.deg2rad(c.drift_deg)
        self.since_lines += 1
        run_lines = pose is None or prior is None or self.since_lines >= c.lines_every or drift
        if run_lines:
            lines = LineSet(np.zeros((0, 3)), np.zeros(0))
            gray = self._gray(state)
            if gray is not None:
                lines = detect_lines(gray, frame.intrinsics, c.line_scale, c.min_line_px)
                self.since_lines = 0
                self.stats["line_estimates"] += 1
                self.stats["drift_reestimates"] += int(drift)
            # vertical-plane normals; near ones only (the depth noise, along the rays, biases far ones)
            walls_n = N[(np.abs(N @ up) < np.sin(np.deg2rad(10.0))) & (P[:, 2] < c.wall_normal_range_m)]
            fitm = fit_manhattan(up, lines, walls_n, prior, c.up_weight, c.wall_weight, c.assign_deg)
            R_abs_cam = fitm.R_cam_abs.T
            if pose is not None:
                self.T_abs_odom = np.eye(4)
                self.T_abs_odom[:3, :3] = R_abs_cam @ pose[:3, :3].T
        else:
            R_abs_cam = T_pred[:3, :3]
        T = np.eye(4)
        T[:3, :3] = R_abs_cam
        if pose is not None:
            T = self.T_abs_odom @ pose
        self.last_T = T

        out = {"world_from_camera": T}
        if floor_plane is not None:
            self.plane_abs = np.linalg.inv(T).T @ floor_plane
            self.plane_abs /= np.linalg.norm(self.plane_abs[:3])
            out["floor"] = Floor(plane_camera=floor_plane, inlier_ratio=inlier_ratio, plane_abs=self.plane_abs.copy())
        else:
            self.stats["floor_missing"] += 1
        walls = find_walls(P @ R_abs_cam.T + T[:3, 3], N @ R_abs_cam.T)
        if walls:
            out["walls"] = walls
        return out

    def _choose_floor(self, fit, carried: np.ndarray | None, pts: np.ndarray) -> tuple[np.ndarray | None, float]:
        """The measured floor, or the carried one while a disagreeing plane has not persisted."""
        c = self.config
        agrees = fit is not None and (
            carried is None
            or (abs(fit.plane_camera[3] - carried[3]) < 0.15 and fit.plane_camera[:3] @ carried[:3] > np.cos(np.deg2rad(5.0)))
        )
        if agrees:
            self.disagree = 0
            return fit.plane_camera, fit.inlier_ratio
        if fit is not None:
            self.disagree += 1
            if self.disagree >= c.floor_switch_frames:
                self.disagree = 0
                return fit.plane_camera, fit.inlier_ratio
        if carried is None:
            return None, 0.0
        plane = carried / np.linalg.norm(carried[:3])
        self.stats["floor_carried"] += 1
        ratio = float(plane_inlier_mask(pts, plane, c.floor_inlier_m, c.floor_inlier_z2).mean())
        return plane, ratio

    def finish(self):
        return dict(self.stats)


@hookimpl
def navaid_register_plugins(register):
    register(ManhattanFloor)
