"""Estimator plugin ``open3d-odometry``: Open3D's tensor RGB-D odometry as the baseline.

Wraps ``open3d.t.pipelines.odometry.rgbd_odometry_multi_scale`` (Open3D ≥ 0.17): frame-to-frame
alignment of the current RGB-D frame (source) onto the previous one (target) with one of Open3D's
three losses:

* ``PointToPlane`` — Park/Steinbrücker-style point-to-plane ICP on projective associations;
* ``Intensity`` — photometric alignment of the intensity images (Steinbrücker et al. 2011);
* ``Hybrid`` — Park, Zhou, Koltun (ICCV 2017): joint photometric + geometric (depth) term.

The result maps source into target, i.e. T_prev_cur, so T_odom_cur = T_odom_prev · T_prev_cur.
Images are used as the sensor gives them (no undistortion), as a user of Open3D would do.
Tracking is reported lost when Open3D's fitness (fraction of pixels with a correspondence) falls
below ``min_fitness`` or the call fails; the pose is then extrapolated with the initial guess.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from navaid import Estimator, PluginConfig, PluginError, Tracking, hookimpl

__all__ = ["Open3dOdometry", "Open3dOdometryConfig"]


class Open3dOdometryConfig(PluginConfig):
    method: Literal["Hybrid", "Intensity", "PointToPlane"] = Field(
        "Hybrid", description="Open3D loss: Hybrid (intensity + depth), Intensity or PointToPlane"
    )
    depth_max: float = Field(3.0, gt=0, description="depths beyond this are ignored (m), > 0")
    iterations: tuple[int, ...] = Field(
        (10, 5, 3),
        min_length=1,
        description="Gauss-Newton iterations per pyramid level, finest first (count ≥ 1 each); "
        "the number of entries is the number of levels",
    )
    init: Literal["identity", "constant-velocity"] = Field(
        "identity",
        description="initial guess of each frame-to-frame motion: identity (Open3D's examples) or "
        "the previous frame's motion",
    )
    min_fitness: float = Field(
        0.05, ge=0, le=1, description="tracking lost below this fraction of pixels with a correspondence (0–1)"
    )
    depth_outlier_trunc: float = Field(0.07, gt=0, description="depth difference beyond which a correspondence is rejected (m)")
    depth_huber_delta: float = Field(0.05, gt=0, description="Huber threshold of the depth residual (m)")
    intensity_huber_delta: float = Field(0.1, gt=0, description="Huber threshold of the intensity residual (intensity in [0, 1])")


class Open3dOdometry(Estimator):
    """Frame-to-frame RGB-D odometry with Open3D's tensor pipeline (the baseline to beat).

    ``pose`` is T_odom_camera (first frame identity); ``pose_information`` is Open3D's 6×6
    information matrix of the frame-to-frame increment (rotation first, then translation), from
    ``compute_odometry_information_matrix`` with the depth outlier threshold; ``tracking`` carries
    Open3D's fitness as the inlier ratio and its inlier RMSE as the residual.
    """

    name = "open3d-odometry"
    Config = Open3dOdometryConfig
    needs = ("depth",)
    uses = ("color",)
    provides = ("pose", "pose_information", "tracking")

    def open(self) -> None:
        import open3d as o3d

        self._o3d = o3d
        odo = o3d.t.pipelines.odometry
        self._method = getattr(odo.Method, self.config.method)
        self._criteria = [odo.OdometryConvergenceCriteria(int(n)) for n in self.config.iterations]
        self._params = odo.OdometryLossParams(
            self.config.depth_outlier_trunc, self.config.depth_huber_delta, self.config.intensity_huber_delta
        )
        self._previous = None
        self._pose = np.eye(4)
        self._motion = np.eye(4)  # T_prev_cur of the last frame
        self._losses = 0
        self._frames = 0

    def _rgbd(self, frame):
        o3d = self._o3d
        depth = np.ascontiguousarray(frame.depth, dtype=np.float32)
        if frame.color is not None:
            color = np.ascontiguousarray(frame.color.astype(np.float32) * (1.0 / 255.0))
        else:
            gray = frame.gray
            if gray is None:
                if self.config.method != "PointToPlane":
                    raise PluginError(f"open3d-odometry {self.config.method} needs colour or amplitude")
                gray = np.zeros_like(depth)
            color = np.ascontiguousarray(np.repeat(gray[..., None], 3, axis=2), dtype=np.float32)
        return o3d.t.geometry.RGBDImage(o3d.t.geometry.Image(color), o3d.t.geometry.Image(depth))

    def process(self, state):
        o3d = self._o3d
        frame = state.frame
        if frame.depth is None:
            raise PluginError("open3d-odometry needs depth")
        current = self._rgbd(frame)
        self._frames += 1
        if self._previous is None:
            self._previous = current
            self._intrinsic = o3d.core.Tensor(frame.intrinsics.matrix, o3d.core.Dtype.Float64)
            return {"pose": self._pose.copy(), "pose_information": np.zeros((6, 6)), "tracking": Tracking(keyframe=True)}
        init = self._motion if self.config.init == "constant-velocity" else np.eye(4)
        ok, reason, information = True, "", np.zeros((6, 6))
        try:
            result = o3d.t.pipelines.odometry.rgbd_odometry_multi_scale(
                current,
                self._previous,
                self._intrinsic,
                o3d.core.Tensor(init, o3d.core.Dtype.Float64),
                1.0,
                self.config.depth_max,
                self._criteria,
                self._method,
                self._params,
            )
            motion = result.transformation.numpy().astype(np.float64)
            fitness, rmse = float(result.fitness), float(result.inlier_rmse)
            if not np.all(np.isfinite(motion)) or fitness < self.config.min_fitness:
                ok, reason = False, "inliers"
        except RuntimeError as exc:
            self.log.warning("frame %d: Open3D odometry failed: %s", frame.index, exc)
            ok, reason, fitness, rmse = False, "failed", 0.0, None
        if ok:
            information = o3d.t.pipelines.odometry.compute_odometry_information_matrix(
                current.depth, self._previous.depth, self._intrinsic, o3d.core.Tensor(motion), self.config.depth_outlier_trunc, 1.0, self.config.depth_max
            ).numpy().astype(np.float64)
        else:
            motion = init
            self._losses += 1
        self._motion = motion
        self._pose = self._pose @ motion
        self._previous = current
        tracking = Tracking(ok=ok, reason=reason, residual=rmse, inlier_ratio=fitness, keyframe=True)
        return {"pose": self._pose.copy(), "pose_information": information, "tracking": tracking}

    def finish(self):
        return {"method": self.config.method, "frames": self._frames, "tracking_losses": self._losses}


@hookimpl
def navaid_register_plugins(register):
    register(Open3dOdometry)
