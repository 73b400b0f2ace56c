"""Scene plugin ``manhattan-floor``: Manhattan orientation and floor plane (helmet paper §3.2–3.3).

Per frame it builds an organised grid cloud with local inverse-depth plane normals
(:mod:`.cloud`), the rough up and yaw from their distribution, the dominant planes along the rough
axes with their precision (:mod:`.planes`), and a planes-only Manhattan rotation
(:func:`.manhattan.fit_manhattan` without lines, cheap). The floor is the lowest horizontal plane
(:func:`.planes.choose_floor`); its normal is the z_Abs of the output orientation (that rotation
on a re-estimation, which every dominant plane constrains: a floor seen as a thin far band is
ill-conditioned alone, the walls fix its pitch; else the orientation carried by the pose), and
its offset the weighted mean over its inliers.

The Manhattan directions are re-estimated (planes, and lines when the planes leave the rotation
uncertain: :mod:`.manhattan`) on a schedule or when the carried orientation drifts from the
frame's planes-only one; between re-estimations the orientation is carried by the odometry as in
the paper: R_{Abs,k} = R_{Abs,0}·R_{0,k} and t_{Abs,k} = t_{0,k}, i.e. T_abs_camera = T_abs_odom ·
pose, where T_abs_odom is a rotation fixed at the last re-estimation.

Fallbacks (``uses: pose``): without a pose the Manhattan directions are re-estimated every frame
with the previous frame's orientation as the prior (it picks the axes' labels), and the
translation of ``world_from_camera`` is zero (a camera-centred absolute frame). When the floor is
not visible, or a horizontal plane that disagrees with the carried floor is seen for fewer than
``floor_switch_frames`` frames, the carried floor (T_abs_cameraᵀ · plane_abs) is provided.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
from pydantic import Field

from navaid import Floor, Frame, Intrinsics, PluginConfig, Scene, State, hookimpl

from .cloud import grid_cloud
from .manhattan import LineSet, detect_lines, fit_manhattan, rough_axes
from .planes import PlaneFit, choose_floor, plane_inlier_mask, rough_up, segment_planes, walls_abs
from .so3 import angle_between_rotations, blend_rotations

__all__ = ["ManhattanFloor"]


class ManhattanFloorConfig(PluginConfig):
    stride: int = Field(4, ge=1, le=16, description="sample every stride-th depth pixel for the cloud (px at a 640-px-wide image, scaled with the width and rounded up: 2 at the SR4000's 176; 1–16)")
    normal_window: int = Field(5, ge=3, le=15, description="local plane window in grid points (odd, 3–15)")
    max_range_m: float = Field(8.0, gt=0.5, le=20.0, description="ignore depth beyond this (m, 0.5–20)")
    planar_rms_m: float = Field(0.005, ge=0.0, le=0.1, description="a window is planar when its plane fit's residual RMS along the rays is at most this (m, 0–0.1) ...")
    planar_rms_z2: float = Field(0.005, ge=0.0, le=0.05, description="... plus this times z² (m/m², 0–0.05; the depth noise grows with z²)")
    line_scale: float = Field(0.5, gt=0.1, le=1.0, description="resolution factor at which LSD runs (0.1–1)")
    min_line_px: float = Field(20.0, ge=5.0, description="shortest line segment kept (full-resolution px, ≥ 5)")
    lines: Literal["auto", "always"] = Field("auto", description="auto: detect lines only when the planes leave a rotation direction with a standard deviation above line_gate_deg; always: every re-estimation (the paper's scheme)")
    line_gate_deg: float = Field(0.5, gt=0.0, le=10.0, description="rotation standard deviation from the planes alone above which lines are detected, and the yaw standard deviation a yaw from lines alone must reach to be taken (deg, 0–10)")
    lines_every: int = Field(10, ge=1, description="with a pose, re-estimate the Manhattan directions every N frames, carrying them by the pose in between (frames, ≥ 1; without a pose: every frame)")
    drift_deg: float = Field(2.0, gt=0.0, le=20.0, description="re-estimate when the frame's planes-only orientation (its z, or all of it when well determined) departs from the carried one by more than this for drift_frames frames, unless the departure is more than the two orientations' uncertainties explain (departure_sigmas) while the odometry tracks (deg, 0–20)")
    assign_deg: float = Field(3.0, gt=0.1, le=10.0, description="line-to-vanishing-point assignment threshold on |d_opt| (deg, 0.1–10)")
    plane_model_deg: float = Field(0.1, ge=0.0, le=10.0, description="model standard deviation of a plane's normal about its Manhattan axis, added to its fit's (deg, 0–10)")
    line_model_deg: float = Field(0.2, ge=0.0, le=10.0, description="model standard deviation of a line's d_opt, added to its LSD precision (deg, 0–10)")
    line_px: float = Field(0.5, gt=0.0, le=10.0, description="a line's d_opt standard deviation is this over its length (px, 0–10)")
    plane_gap_m: float = Field(0.08, gt=0.0, le=1.0, description="planes along one axis are split where their offsets are more than this apart (m, 0–1)")
    min_plane_points: int = Field(40, ge=10, description="grid points a plane needs (count, ≥ 10)")
    floor_inlier_m: float = Field(0.02, gt=0.0, le=0.2, description="plane inlier distance at zero depth; also the depth noise model of the plane fits (m, 0–0.2)")
    floor_inlier_z2: float = Field(0.004, ge=0.0, le=0.05, description="inlier distance growth with depth² (m/m², 0–0.05)")
    drift_rate_deg: float = Field(0.005, ge=0.0, le=1.0, description="with a pose, the carried orientation's standard deviation grows by this per frame; a scheduled re-estimation updates it weighted by the two variances (deg per frame, 0–1)")
    max_departure_deg: float = Field(10.0, gt=0.0, le=180.0, description="with a pose that keeps tracking (a lost `tracking` makes the next frames re-estimate at once), a frame departing from a well-determined carried orientation (σ ≤ line_gate_deg) by more than this is not drift and is ignored (deg, 0–180)")
    departure_sigmas: float = Field(3.0, gt=0.0, description="with a pose that keeps tracking, a frame departing from the carried orientation by more than drift_deg and by more than this many standard deviations of the two orientations combined (the carried σ and the frame's fit σ) is not drift and is ignored (count, > 0)")
    drift_frames: int = Field(5, ge=1, description="with a pose, frames the frame's orientation must depart from the carried one (drift_deg) before it replaces it, on a schedule or not (frames, ≥ 1; 1 = at once)")
    floor_switch_frames: int = Field(5, ge=1, description="frames a floor that disagrees with the carried one must persist before it replaces it (frames, ≥ 1)")
    seed: int = Field(0, description="random seed of the normal clustering")


class ManhattanFloor(Scene):
    """Manhattan absolute frame (``world_from_camera``), floor plane (``floor``) and Manhattan
    walls (``walls``, absolute frame) of each frame; see the module docstring for the method."""

    name = "manhattan-floor"
    Config = ManhattanFloorConfig
    needs = ("depth",)
    uses = ("pose", "tracking", "color", "imu")
    provides = ("world_from_camera", "floor", "walls")

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self.rng = np.random.default_rng(self.config.seed)
        self.T_abs_odom: np.ndarray | None = None  # rotation fixed at the last re-estimation
        self.last_T: np.ndarray | None = None  # T_abs_camera of the previous frame
        self.plane_abs: np.ndarray | None = None  # floor in the absolute frame
        self.since_lines = 0
        self.disagree = 0
        self.head_m: float | None = None  # the camera's height above the floor it last measured (m)
        self.departing = 0  # consecutive frames whose fit departs from the carried orientation
        self.sigma_carried_deg = 0.0  # the carried orientation's standard deviation (deg)
        self.lost_since_reestimate = False  # the odometry lost tracking since the last re-estimation
        self.stats = {"line_estimates": 0, "drift_reestimates": 0, "reestimates_fused": 0, "departures_not_drift": 0, "floor_carried": 0, "floor_missing": 0}

    def open(self) -> None:
        """Load the compiled kernels (numba's on-disk cache, compiling when absent) on a small
        synthetic floor-and-wall depth image, so that the first frames do not pay for it."""
        k = Intrinsics(width=64, height=48, fx=50.0, fy=50.0, cx=31.5, cy=23.5)
        v, u = np.mgrid[0:48, 0:64].astype(np.float64)
        y = (v - k.cy) / k.fy
        floor = np.where(y > 0.05, 0.6 / np.maximum(y, 1e-3), np.inf)  # the floor 0.6 m below
        depth = np.minimum(floor, 3.0).astype(np.float32)  # a wall 3 m ahead
        cloud = grid_cloud(Frame(index=0, timestamp=0.0, intrinsics=k, depth=depth), 1, 5)
        c = self.config
        planes = segment_planes(cloud.planar_points, cloud.planar_normals, np.eye(3), c.floor_inlier_m, c.floor_inlier_z2)
        fit_manhattan(np.array([0.0, -1.0, 0.0]), np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]).T, planes, None, None)

    # -- helpers -----------------------------------------------------------------------------
    @staticmethod
    def _line_image(state: State) -> np.ndarray | None:
        """The image LSD runs on: the colour image (RGB), else the gray one, else None."""
        color = state.frame.color
        return np.ascontiguousarray(color) if color is not None else state.frame.gray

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
        stride = max(1, int(np.ceil(c.stride * frame.intrinsics.width / 640)))
        cloud = grid_cloud(frame, stride, c.normal_window, c.max_range_m, c.planar_rms_m, c.planar_rms_z2)
        pts = cloud.valid_points
        if len(pts) < 50:
            return None
        P, N = cloud.planar_points, cloud.planar_normals
        pose = state.pose
        lost = state.tracking is not None and not state.tracking.ok  # the pose was extrapolated
        self.lost_since_reestimate |= lost
        # tracking lost: re-estimate as without a pose, the previous frame's orientation the prior
        # (the pose may have jumped)
        T_pred = self._predicted(None if self.lost_since_reestimate else pose)
        prior = None if T_pred is None else T_pred[:3, :3].T  # R_cam_abs

        up = rough_up(N, self._reference_up(state), None if prior is None else prior[:, 2], self.rng)
        self.since_lines += 1
        # the carried orientation uncertain (a start with no wall in view): gather evidence every frame
        uncertain = self.sigma_carried_deg > c.line_gate_deg
        reestimate = (pose is None or prior is None or self.T_abs_odom is None or self.since_lines >= c.lines_every
                      or uncertain or self.lost_since_reestimate)
        # rough axes: from the normals on a re-estimation, else the carried orientation
        R_rough = rough_axes(up, N, prior)[0] if reestimate else prior
        planes = segment_planes(P, N, R_rough, c.floor_inlier_m, c.floor_inlier_z2, gap_m=c.plane_gap_m, min_points=c.min_plane_points)
        fit = self._fit(up, R_rough, planes, prior, state if reestimate else None)
        carrying = pose is not None and prior is not None and self.T_abs_odom is not None
        if carrying and not self.lost_since_reestimate:
            # the odometry tracks; the frame's fit departs from the carried orientation: drift, or
            # a frame whose planes mislead (a stairwell's treads and walls at the top of a flight);
            # only a departure that persists for drift_frames frames replaces the carried one
            departure = self._departure_deg(fit, prior)
            # more than the two orientations' uncertainties explain (the carried one grows by the
            # odometry's drift rate, so a tracking odometry cannot have drifted that far)
            unexplained = departure > c.drift_deg and departure > c.departure_sigmas * float(np.hypot(self.sigma_carried_deg, fit.sigma_deg))
            # max_departure_deg bounds the drift of a carried orientation that was well determined;
            # an uncertain one (a first frame whose yaw nothing fixed) gives way after drift_frames
            misleading = (departure > c.max_departure_deg and not uncertain) or unexplained
            self.departing = self.departing + 1 if c.drift_deg < departure and not misleading else 0
            self.sigma_carried_deg += c.drift_rate_deg
            if misleading:
                # more than the odometry drifts while it tracks: the view misleads (the faces of
                # a box turned off the room's axes filling the image: 26° in cluttered 1's
                # look-around walk, 5.4° in cluttered 2's); the carried orientation stays
                self.stats["departures_not_drift"] += 1
                if reestimate:
                    reestimate = False
                    self.since_lines = 0
            elif reestimate and 0 < self.departing < c.drift_frames:
                reestimate = False  # a scheduled re-estimation waits (and is retried next frame)
            elif reestimate and not self.departing:
                # a re-estimation within drift of the carried orientation updates it as a Kalman
                # filter would: weighted by the two variances (the frame's σ from its fit)
                sc2, sf2 = self.sigma_carried_deg ** 2, fit.sigma_deg ** 2
                fused = blend_rotations(prior, fit.R_cam_abs, sc2 / max(sc2 + sf2, 1e-12))
                fused_sigma = float(np.sqrt(sc2 * sf2 / max(sc2 + sf2, 1e-12)))
                fit = dataclasses.replace(fit, R_cam_abs=fused, sigma_deg=fused_sigma)
                self.stats["reestimates_fused"] += 1
            elif not reestimate and self.departing >= c.drift_frames:
                self.stats["drift_reestimates"] += 1
                fit = self._fit(up, R_rough, planes, prior, state)
                reestimate = True
        if reestimate:
            self.sigma_carried_deg = fit.sigma_deg
            self.lost_since_reestimate = lost
            self.since_lines = 0
            R_abs_cam = fit.R_cam_abs.T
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

        # the floor's normal is the output's z_Abs (in camera coordinates): the frame's fit on a
        # re-estimation, else the orientation carried by the pose (a floor seen beside a single
        # wall fixes its own tilt worse than the odometry carries it)
        up_cam = T[2, :3].copy()
        # the floor carried into this frame by its final orientation (after a re-estimation, the
        # new one: the floor's normal stays z_Abs)
        carried = None if (T_pred is None or self.plane_abs is None) else T.T @ self.plane_abs
        floor = choose_floor(planes, up_cam, carried)
        floor_plane, inlier_ratio = self._choose_floor(
            None if floor is None else self._floor_plane(floor, up_cam, own_normal=reestimate), carried, pts
        )
        out = {"world_from_camera": T}
        if floor_plane is not None:
            self.plane_abs = np.linalg.inv(T).T @ floor_plane
            self.plane_abs /= np.linalg.norm(self.plane_abs[:3])
            out["floor"] = Floor(plane_camera=floor_plane, inlier_ratio=inlier_ratio, plane_abs=self.plane_abs.copy())
        else:
            self.stats["floor_missing"] += 1
        walls = walls_abs(planes, R_abs_cam, T[:3, 3])
        if walls:
            out["walls"] = walls
        return out

    def _departure_deg(self, fit, R_carried: np.ndarray) -> float:
        """How far ``fit`` departs from the carried R_cam_abs (deg): its z, or all of it when well
        determined (σ ≤ ``line_gate_deg``)."""
        angle = np.arccos(np.clip(fit.R_cam_abs[:, 2] @ R_carried[:, 2], -1, 1))
        if fit.sigma_deg <= self.config.line_gate_deg:
            angle = max(angle, angle_between_rotations(fit.R_cam_abs, R_carried))
        return float(np.rad2deg(angle))

    def _fit(self, up: np.ndarray, R_rough: np.ndarray, planes: list[PlaneFit], prior: np.ndarray | None, state: State | None):
        """The frame's Manhattan fit: planes only (``state`` None), or a re-estimation that may
        detect lines in ``state``'s image."""
        c = self.config
        detect = None
        if state is not None:
            def detect() -> LineSet:
                self.stats["line_estimates"] += 1
                image = self._line_image(state)
                if image is None:
                    return LineSet(np.zeros((0, 3)), np.zeros(0))
                return detect_lines(image, state.frame.intrinsics, c.line_scale, c.min_line_px)
        return fit_manhattan(
            up, R_rough, planes, detect, prior, lines=c.lines, line_gate_deg=c.line_gate_deg, assign_deg=c.assign_deg,
            plane_model_deg=c.plane_model_deg, line_px=c.line_px, line_model_deg=c.line_model_deg,
            prior_sigma_deg=self.sigma_carried_deg,
        )

    def _floor_plane(self, floor: PlaneFit, up: np.ndarray, own_normal: bool) -> np.ndarray:
        """[n, d] of the chosen floor plane: n = ``up`` (the Manhattan z_Abs, constrained by every
        dominant plane) unless ``own_normal`` (``up`` is this frame's own estimate) and the floor's
        own normal is more than 3° from it; d the mean of −n·X over its inliers weighted 1/σ² (σ
        the depth-dependent inlier distance). An ``up`` carried by the pose is kept: a floor patch
        3–10° off it is a poor fit (a sliver of floor beside a stairwell), not a tilted floor."""
        c = self.config
        n = up if (not own_normal or floor.normal @ up > np.cos(np.deg2rad(3.0))) else floor.normal
        z = floor.points[:, 2]
        w = 1.0 / (c.floor_inlier_m + c.floor_inlier_z2 * z * z) ** 2
        d = -float(((floor.points @ n) * w).sum() / w.sum())
        return np.array([*n, d])

    def _choose_floor(self, plane: np.ndarray | None, carried: np.ndarray | None, pts: np.ndarray) -> tuple[np.ndarray | None, float]:
        """The measured floor, or the carried one while a disagreeing plane has not persisted;
        with its inlier ratio among the valid points."""
        c = self.config
        agrees = plane is not None and (
            carried is None
            or (abs(plane[3] - carried[3]) < 0.15 and plane[:3] @ carried[:3] > np.cos(np.deg2rad(5.0)))
        )
        if plane is not None and not agrees:
            self.disagree += 1
            # a walker's head stays at its height above the floor it stands on: a plane that has
            # persisted replaces the carried floor only when it is nearer that height than the
            # carried one (the user went up or down stairs, or the carried floor drifted), not
            # the bottom of a stairwell seen from its edge (stairs-down seed 14: 0.96 m lower)
            nearer_head = self.head_m is None or abs(plane[3] - self.head_m) < abs(carried[3] - self.head_m)
            agrees = self.disagree >= c.floor_switch_frames and nearer_head
        if agrees:
            self.disagree = 0
            self.head_m = float(plane[3])
        elif carried is None:
            return None, 0.0
        else:
            plane = carried / np.linalg.norm(carried[:3])
            self.stats["floor_carried"] += 1
        ratio = float(plane_inlier_mask(pts, plane, c.floor_inlier_m, c.floor_inlier_z2).mean())
        return plane, ratio

    def finish(self):
        return dict(self.stats)


@hookimpl
def navaid_register_plugins(register):
    register(ManhattanFloor)
