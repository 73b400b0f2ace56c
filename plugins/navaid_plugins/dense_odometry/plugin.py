"""The navaid estimator ``dense-odometry`` (see the package docstring and :mod:`.tracker`).

Choices where the paper leaves room (all configurable):

* Intensity: luminance of the colour image (0.299 R + 0.587 G + 0.114 B, as :attr:`Frame.gray`),
  or the ToF amplitude when there is no colour, divided by one fixed scale for the whole run (the
  99.5th percentile of the first amplitude image) and saturated at 1. :attr:`Frame.gray` rescales
  every frame by its own percentile, which breaks brightness constancy between the keyframe and
  the current frame whenever a bright object enters or leaves the view (a rendered pair with a
  bright reflector in the second frame: lost with per-frame scaling, 0.46 mm with the fixed one).
* Lens distortion: when the intrinsics carry distortion coefficients (TUM fr1/fr2 are not
  undistorted), intensity and depth are undistorted first (``undistort``), so the pinhole
  projection of the residuals is exact; the images keep the camera matrix K.
* IMU: gyro samples (camera frame, rad/s) replace the rotation of the constant-velocity prior.
  Accelerometer-only frames (TUM's Kinect) are not used. TUM records the Kinect accelerometer in
  its own axes; fitted against the fr1/rpy ground truth (3466 samples with |a| within 0.5 m/s² of
  g), the camera (OpenCV) axes are x = −a_x, y = −a_y, z = a_z within 3°, the specific force
  pointing up, median misfit 2.2° (the hand's accelerations). Even so it measures only the gravity
  direction (roll and pitch, no yaw, no rate), so it cannot predict the inter-frame rotation that
  the prior needs; the constant-velocity model does that.
* numba kernels are compiled (or loaded from the on-disk cache) in :meth:`DenseOdometry.open`,
  not on the first frame.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from pydantic import Field

from navaid import Estimator, Frame, Intrinsics, PluginConfig, PluginError, Tracking

from .keyframe import KeyframePolicy
from .pyramid import Undistorter, build_pyramid, inverse_depth, level_count
from .solver import SolverSettings, se3_exp
from .tracker import DenseTracker, LossCriteria, TrackerSettings

__all__ = ["DenseOdometry", "DenseOdometryConfig"]


class DenseOdometryConfig(PluginConfig):
    undistort: Literal["none", "intensity", "both"] = Field(
        "intensity",
        description="which images to undistort when the intrinsics carry distortion coefficients: none, "
        "intensity only (depth registered by the sensor is already pinhole), or both",
    )
    depth_min: float = Field(0.1, gt=0, description="depths at or below this are invalid (m), > 0")
    depth_max: float = Field(10.0, gt=0, description="depths at or beyond this are invalid (m), > depth_min")
    levels: int | None = Field(
        None, ge=1, le=6, description="pyramid levels (1–6); default: halve until the shorter side would drop below 20 px"
    )
    finest_level: int = Field(0, ge=0, description="finest pyramid level optimised (0 = full resolution, ≥ 0)")
    iterations: tuple[int, ...] = Field(
        (8, 6, 4),
        min_length=1,
        description="LM iterations per level, coarsest first (count ≥ 1; the last repeats for the finer levels)",
    )
    max_points: tuple[int, ...] = Field(
        (6000, 6000, 6000, 3000, 1200),
        min_length=1,
        description="most keyframe pixels tracked per level, finest first (count ≥ 6; the last repeats)",
    )
    gradient_share: float = Field(
        0.5, ge=0, le=1, description="share of each level's point budget given to the highest-gradient pixels; "
        "the rest are spread evenly over the other valid pixels (0–1)"
    )
    skip_depth_edges: bool = Field(
        False,
        description="never select keyframe pixels at depth discontinuities (3×3 spread beyond edge_ratio); "
        "off by default: on TUM fr1 the silhouettes carry much of the information",
    )
    student_t_nu: float = Field(
        2.0,
        gt=0,
        description="degrees of freedom of the Student-t robust weights (> 0); 2: the residuals of "
        "TUM fr1 are heavy-tailed (maximum-likelihood fits give ν ≈ 1–1.7), see docs/dense-odometry.md",
    )
    edge_ratio: float = Field(
        0.1, gt=0, description="relative spread of inverse depth (fraction) above which 2×2 pixels straddle a depth edge"
    )
    keyframe_min_overlap: float = Field(0.8, ge=0, le=1, description="new keyframe below this fraction of keyframe points in view (0–1)")
    keyframe_max_rotation_deg: float = Field(2.0, gt=0, description="new keyframe beyond this rotation from the keyframe (deg)")
    keyframe_max_translation: float = Field(0.08, gt=0, description="new keyframe beyond this translation from the keyframe (m)")
    keyframe_min_inlier_ratio: float = Field(0.5, ge=0, le=1, description="new keyframe below this fraction of residuals within 3σ (0–1)")
    lost_min_overlap: float = Field(0.3, ge=0, le=1, description="tracking lost below this fraction of keyframe points in view (0–1)")
    lost_min_inlier_ratio: float = Field(0.5, ge=0, le=1, description="tracking lost below this fraction of residuals within 3σ (0–1)")
    lost_max_jump_deg: float = Field(15.0, gt=0, description="tracking lost when the estimate rotates this far from the prediction (deg)")
    lost_max_jump_m: float = Field(0.15, gt=0, description="tracking lost when the estimate moves this far from the prediction (m)")
    residuals: Literal["both", "intensity", "inverse-depth"] = Field(
        "both", description="residual kinds minimised: both (the method), or one alone (for ablations)"
    )
    use_gyro: bool = Field(True, description="use the frame's gyro samples (camera frame) as the rotation prior")


class DenseOdometry(Estimator):
    """Dense RGB-D visual odometry, keyframe-to-frame, photometric + inverse-depth residuals.

    Provides ``pose`` (T_odom_camera, first frame identity), ``pose_information`` (6×6 Gauss-Newton
    information of the keyframe-to-frame estimate, rotation first, residuals normalised by their
    Student-t scales; zero when not measured) and ``tracking``. Tracking losses are counted by
    reason in report.json (``tracking_losses``), with the frames they happened at.
    Needs ``depth``; uses ``color`` (else ToF ``amplitude``) as intensity and ``imu`` gyro samples.
    """

    name = "dense-odometry"
    Config = DenseOdometryConfig
    needs = ("depth",)
    uses = ("color", "amplitude", "imu")
    provides = ("pose", "pose_information", "tracking")

    def _settings(self) -> TrackerSettings:
        c = self.config
        if c.depth_max <= c.depth_min:
            raise PluginError(f"dense-odometry: depth_max ({c.depth_max} m) must exceed depth_min ({c.depth_min} m)")
        return TrackerSettings(
            max_points=tuple(c.max_points),
            gradient_share=c.gradient_share,
            skip_depth_edges=c.skip_depth_edges,
            solver=SolverSettings(
                iterations=tuple(c.iterations),
                nu=c.student_t_nu,
                edge_ratio=c.edge_ratio,
                finest_level=c.finest_level,
                photometric=c.residuals != "inverse-depth",
                geometric=c.residuals != "intensity",
            ),
            keyframe=KeyframePolicy(
                min_overlap=c.keyframe_min_overlap,
                max_rotation=np.radians(c.keyframe_max_rotation_deg),
                max_translation=c.keyframe_max_translation,
                min_inlier_ratio=c.keyframe_min_inlier_ratio,
            ),
            loss=LossCriteria(
                min_overlap=c.lost_min_overlap,
                min_inlier_ratio=c.lost_min_inlier_ratio,
                max_jump_rotation=np.radians(c.lost_max_jump_deg),
                max_jump_translation=c.lost_max_jump_m,
            ),
        )

    def open(self) -> None:
        self._tracker_settings = self._settings()
        self._tracker = DenseTracker(self._tracker_settings)
        self._undistorter: Undistorter | None = None
        self._undistorter_for: Intrinsics | None = None
        self._losses: dict[str, int] = {}
        self._lost_frames: list[int] = []
        self._frames = 0
        self._amplitude_scale: float | None = None
        _warm_up(self._tracker_settings)

    def _pyramid(self, frame: Frame):
        if frame.depth is None:
            raise PluginError("dense-odometry needs depth")
        if frame.color is not None:
            gray = cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY).astype(np.float32) * np.float32(1.0 / 255.0)
        elif frame.amplitude is not None:
            gray = self._amplitude_intensity(frame.amplitude)
        else:
            raise PluginError("dense-odometry needs colour or ToF amplitude for its photometric residual")
        depth = np.asarray(frame.depth, dtype=np.float32)
        intr = frame.intrinsics
        if depth.shape != (intr.height, intr.width) or gray.shape != depth.shape:
            raise PluginError(f"dense-odometry: image {gray.shape}/{depth.shape} does not match the intrinsics {intr.width}×{intr.height}")
        if self.config.undistort != "none" and Undistorter.needed(intr):
            if self._undistorter_for != intr:
                self._undistorter, self._undistorter_for = Undistorter(intr), intr
            gray = self._undistorter.gray(gray)
            if self.config.undistort == "both":
                depth = self._undistorter.depth(depth)
        levels = self.config.levels or level_count(intr.width, intr.height)
        rho = inverse_depth(depth, self.config.depth_min, self.config.depth_max)
        return build_pyramid(gray, rho, intr, levels, self.config.edge_ratio)

    def _amplitude_intensity(self, amplitude: np.ndarray) -> np.ndarray:
        """ToF amplitude as intensity: amplitude / the run's fixed scale, saturated at 1 as
        :attr:`Frame.gray` does (float32 in [0, 1])."""
        a = np.asarray(amplitude, dtype=np.float32)
        if self._amplitude_scale is None:
            top = float(np.percentile(a, 99.5)) if a.size else 0.0
            if top <= 0:
                return np.zeros_like(a)
            self._amplitude_scale = top
        return np.minimum(a * np.float32(1.0 / self._amplitude_scale), np.float32(1.0))

    def process(self, state):
        frame = state.frame
        pyramid = self._pyramid(frame)
        gyro = _gyro_rotation(frame, self._tracker.last_timestamp) if self.config.use_gyro else None
        result = self._tracker.track(pyramid, frame.timestamp, gyro)
        self._frames += 1
        if not result.ok:
            self._losses[result.reason] = self._losses.get(result.reason, 0) + 1
            self._lost_frames.append(frame.index)
            self.log.info("frame %d: tracking lost (%s)", frame.index, result.reason)
        self.context.report["tracking_losses"] = dict(self._losses)
        self.context.report["lost_frames"] = list(self._lost_frames)
        self.context.report["keyframes"] = self._tracker.keyframes
        a = result.alignment
        tracking = Tracking(
            ok=result.ok,
            reason=result.reason,
            residual=None if a is None else float(a.cost),
            inlier_ratio=None if a is None else float(a.inlier_ratio),
            keyframe=result.keyframe,
            iterations=None if a is None else a.iterations,
        )
        return {"pose": result.pose.copy(), "pose_information": result.information, "tracking": tracking}

    def finish(self):
        return {"frames": self._frames, "keyframes": self._tracker.keyframes, "tracking_losses": dict(self._losses), "lost_frames": list(self._lost_frames)}


def _gyro_rotation(frame: Frame, t_previous: float | None) -> np.ndarray | None:
    """R_prev_cur integrated over [t_previous, frame.timestamp] from the frame's gyro samples
    (camera frame, rad/s), each rate held from the previous sample (or t_previous) up to its own
    time and the last one up to the frame; None without gyro samples or a previous frame."""
    samples = sorted((s for s in frame.imu if s.gyro is not None), key=lambda s: s.timestamp)
    if not samples or t_previous is None:
        return None
    R = np.eye(3)
    t = t_previous
    for sample in samples:
        end = min(max(sample.timestamp, t), frame.timestamp)
        R = R @ se3_exp(np.concatenate([np.zeros(3), np.asarray(sample.gyro) * (end - t)]))[:3, :3]
        t = end
    return R @ se3_exp(np.concatenate([np.zeros(3), np.asarray(samples[-1].gyro) * (frame.timestamp - t)]))[:3, :3]


def _warm_up(settings: TrackerSettings) -> None:
    """Run the tracker on two small synthetic frames so every numba kernel is compiled (or loaded
    from its cache) before the first real frame is timed."""
    intr = Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5)
    rng = np.random.default_rng(0)
    gray = cv2.GaussianBlur(rng.random((48, 64), dtype=np.float32), (5, 5), 1.5)
    rho = np.full((48, 64), 0.5, np.float32)
    tracker = DenseTracker(settings)
    for t in (0.0, 1.0 / 30):
        tracker.track(build_pyramid(gray, rho, intr, 2), t)
