"""Estimator plugin ``vro-ficp``: the Co-Robotic Cane's 6-DOF pose estimation (Ye et al. 2016, §IV).

Per frame i:

1. The frame becomes a :class:`~.view.View` (Gaussian-filtered intensity and range, validity from
   the ToF confidence map or the depth).
2. VRO-FICP against frame i−1 gives z_(i−1)i and its bootstrap Ω (:mod:`.motion`). When it fails,
   constant motion is assumed: the previous edge's z_(i−2)(i−1) and Ω_(i−2)(i−1) are used for
   E_(i−1)i (paper §IV.B). The chain of these edges is the dead-reckoning (DR) trajectory.
3. Frame i becomes a keyframe when it has moved more than ``keyframe_translation_m`` or
   ``keyframe_rotation_deg`` from the newest keyframe. A new keyframe gets edges from the
   ``keyframe_edges`` most recent older keyframes (not i−1, already linked): spans of one and two
   keyframe spacings. They are added only when VRO-FICP succeeds on them with feature
   correspondences, all bootstrap standard deviations are below ``keyframe_max_sigma_rot_deg`` /
   ``keyframe_max_sigma_trans_m`` ("no edge is created if VRO-FICP fails or the pose change
   uncertainties are large") and, a choice of ours, VRO and FICP agree within that uncertainty
   (``keyframe_max_disagreement``). They carry a Huber kernel. Choices of ours, measured on the
   sim's ToF loops: edges only at keyframes bound the cost to 1 + ``keyframe_edges`` estimates on
   a keyframe and 1 on the frames between; a direct estimate over 3–6 frames (10–20 cm) is more
   accurate than the chain of consecutive ones, while over 12 frames (40 cm) its rotation error is
   already twice the chain's, so edges reach back only a few keyframes.
4. iSAM2 incorporates the new node and edges; ``pose`` is its estimate of x_i.

At the end of a run (``finish``) Levenberg–Marquardt optimises the whole graph; its poses replace
trajectory.tum, and the DR trajectory is written to ``trajectory_dead_reckoning.tum``.

How FICP refines VRO (``refinement``, a choice the paper leaves open): ``auto`` replaces VRO's
estimate by FICP's on ToF frames and fuses the two by their information on RGB-D frames. Measured
while building this plugin: on the VCU SR4000 frames VRO alone moved a static camera by up to
6 cm (its feature points carry range bias the bootstrap cannot see) while FICP kept it under
1 cm; on TUM fr1/rpy (fast rotation, Kinect v1) ICP started from the ground truth drifts from it
by ~0.5° per frame pair, and replacing VRO by FICP raised the RPE from 0.05 to 0.08 m/s, while
fusing kept the better of the two per direction.

Provides ``pose`` (T_odom_camera, frame 0 = identity), ``pose_information`` (Ω of E_(i−1)i,
rotation first) and ``tracking`` (``ok`` False when the constant-motion fallback was used;
``residual`` = final RMS residual divided by ``icp_huber_m``, unitless; ``inlier_ratio`` = VRO
inliers / ratio-test matches). Uses ``color`` + ``depth`` (RGB-D) or ``amplitude`` + ``points`` +
``confidence`` (ToF); a frame with neither raises PluginError.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from pydantic import Field
from threadpoolctl import ThreadpoolController

from navaid import Estimator, Frame, Intrinsics, PluginConfig, Tracking
from navaid.tum import write_trajectory

from .features import FeatureDetector, feature_points, ratio_matches
from .ficp import point_to_plane_icp, source_points, surface_samples
from .geometry import rotation_angle, so3_log
from .motion import Measurement, MotionSettings, estimate_motion
from .pose_graph import PoseGraph
from .uncertainty import bootstrap_sigmas, information_from_sigmas
from .vro import ransac_arun
from .view import View, ViewSettings, build_view

__all__ = ["VroFicpEstimator", "VroFicpConfig"]


class VroFicpConfig(PluginConfig):
    # -- views
    intensity_sigma_px: float = Field(1.0, ge=0, le=5, description="Gaussian filter σ on the intensity/amplitude image (px, 0 = off, ≤ 5)")
    range_sigma_px: float = Field(1.0, ge=0, le=5, description="Gaussian filter σ on the range/depth image (px, 0 = off, ≤ 5)")
    edge_fraction: float = Field(0.03, gt=0, le=0.5, description="range jump, as a fraction of the range, that marks a depth edge (unitless, (0, 0.5])")
    min_confidence: float = Field(0.3, ge=0, le=1, description="ToF confidence below which a pixel is discarded (unitless, [0, 1])")
    min_range_m: float = Field(0.2, ge=0, description="nearest valid range/depth (m, ≥ 0)")
    max_range_m: float | None = Field(None, gt=0, le=20, description="farthest valid range/depth (m, ≤ 20); default 5 for ToF (the SR4000's range), 3 for RGB-D (structured-light noise > 2.5 cm beyond)")
    # -- VRO
    feature_max_width: int = Field(320, ge=64, description="images wider than this are reduced by an integer factor for SIFT (px, ≥ 64)")
    sift_contrast_threshold: float | None = Field(
        None, gt=0, le=0.2,
        description="OpenCV SIFT contrastThreshold (unitless, (0, 0.2]); default 0.02 on RGB-D, 0.005 on ToF "
        "(176×144 amplitude images have little contrast: at 0.02 the sim's office loop gives 10-30 features a frame)",
    )
    max_features: int | None = Field(
        None, ge=0, le=5000,
        description="SIFT features kept per view, strongest response first (count, 0 = all, ≤ 5000); default 200 on ToF "
        "(the cost of 54 frames/s), all on RGB-D (on TUM fr1/rpy 200 raised the dead-reckoning RPE from 0.057 to 0.068 m/s)",
    )
    ratio: float = Field(0.8, gt=0, le=1, description="Lowe's ratio test: nearest / second-nearest descriptor distance (unitless, (0, 1])")
    ransac_threshold_m: float = Field(0.03, gt=0, le=0.5, description="RANSAC inlier bound on the 3D residual ‖p − Rq − T‖ (m, ≤ 0.5)")
    ransac_iterations: int = Field(200, ge=10, le=5000, description="most RANSAC 3-point hypotheses per estimate (count, 10–5000)")
    ransac_confidence: float = Field(0.999, gt=0, lt=1, description="RANSAC stops once an all-inlier sample has been drawn with this probability (unitless, (0, 1))")
    min_inliers: int = Field(10, ge=4, description="fewest RANSAC inliers for VRO to succeed (count, ≥ 4)")
    min_inlier_ratio: float = Field(0.2, ge=0, le=1, description="fewest inliers as a fraction of the matches (unitless, [0, 1])")
    # -- FICP
    icp: bool = Field(True, description="refine VRO with FICP (point-to-plane ICP in the features' convex hull)")
    refinement: Literal["auto", "replace", "fuse"] = Field(
        "auto",
        description="how FICP refines VRO: replace (the paper's refinement), fuse (information-weighted "
        "combination per direction), or auto: replace on ToF frames, fuse on RGB-D frames",
    )
    icp_source_points: int = Field(1500, ge=50, description="most current-view points ICP aligns (count, ≥ 50; grid-subsampled)")
    icp_samples: int = Field(6000, ge=100, description="most points with normals sampled per view on a pixel grid, the ICP target (count, ≥ 100)")
    icp_max_distance_m: float = Field(0.05, gt=0, le=1, description="ICP correspondence gate (m, ≤ 1)")
    icp_huber_m: float = Field(0.01, gt=0, le=0.2, description="Huber threshold of the point-to-plane residual (m, ≤ 0.2)")
    icp_iterations: int = Field(12, ge=1, le=100, description="most Gauss-Newton steps of ICP (count, 1–100)")
    min_hull_fraction: float = Field(0.15, ge=0, le=1, description="below this fraction of a view's samples inside the features' hull, ICP uses all points (unitless, [0, 1])")
    min_hull_conditioning: float = Field(1e-2, ge=0, le=1, description="λmin/λmax of the hull points' point-to-plane Hessian (rotation scaled by the range) below which the hull is degenerate and ICP uses all points (unitless, [0, 1])")
    icp_min_conditioning: float = Field(3e-3, ge=0, le=1, description="ICP eigen-directions with λ below this × λmax are left at VRO's estimate (unitless, [0, 1])")
    icp_min_overlap: float = Field(0.6, ge=0, le=1, description="an ICP result is accepted only when at least this fraction of its points found a correspondence (fraction, [0, 1])")
    icp_feature_bound: float = Field(1.0, gt=0, description="an ICP result is rejected when the VRO inliers' RMS 3D residual under it exceeds this × ransac_threshold_m (unitless, > 0)")
    icp_max_rmse_m: float = Field(0.015, gt=0, le=0.2, description="an ICP result is accepted only when its RMS point-to-plane residual is below this (m, ≤ 0.2)")
    # -- uncertainty
    bootstrap_draws: int = Field(50, ge=5, le=1000, description="bootstrap pose changes (count, 5–1000; paper: 50)")
    bootstrap_fraction: float = Field(0.75, gt=0, le=1, description="K = min(fraction·N, cap) correspondences per draw (unitless, (0, 1]; paper: 0.75)")
    bootstrap_cap: int = Field(40, ge=3, description="K = min(fraction·N, cap) (count, ≥ 3; paper: 40)")
    min_sigma_rot_deg: float = Field(0.01, gt=0, description="floor on each rotation standard deviation (deg, > 0)")
    min_sigma_trans_m: float = Field(1e-4, gt=0, description="floor on each translation standard deviation (m, > 0)")
    # -- pose graph
    pose_graph: bool = Field(True, description="build and optimise the pose graph (off: pose = dead reckoning)")
    keyframe_edges: int | None = Field(
        None, ge=0, le=10,
        description="a new keyframe gets edges from this many most recent older keyframes, bounding the cost (count, 0–10); "
        "default 2 on ToF, 1 on RGB-D (on TUM fr1/rpy's fast rotations edges two keyframes back made the PGO rotation RPE worse than dead reckoning's)",
    )
    keyframe_translation_m: float = Field(0.1, gt=0, description="a frame this far from the newest keyframe becomes one (m, > 0)")
    keyframe_rotation_deg: float | None = Field(
        None, gt=0, le=90,
        description="a frame rotated this much from the newest keyframe becomes one (deg, ≤ 90); default 8 on ToF, 4 on RGB-D (TUM fr1/rpy turns ~2° a frame)",
    )
    keyframe_max_sigma_rot_deg: float = Field(1.0, gt=0, description="non-consecutive edge only when every rotation σ is below (deg, > 0)")
    keyframe_max_sigma_trans_m: float = Field(0.02, gt=0, description="non-consecutive edge only when every translation σ is below (m, > 0)")
    keyframe_max_disagreement: float = Field(16.8, gt=0, description="non-consecutive edge only when VRO and FICP agree: Mahalanobis distance² under the bootstrap σ below this (unitless, > 0; 16.8 = χ²₆ at 99 %)")
    isam2_relinearize_threshold: float = Field(0.01, gt=0, description="iSAM2 relinearisation threshold on the tangent update (rad/m, > 0)")
    isam2_relinearize_skip: int = Field(10, ge=1, description="iSAM2 checks relinearisation every this many updates (count, ≥ 1)")
    batch_iterations: int = Field(100, ge=0, le=10000, description="Levenberg-Marquardt iterations at the end of the run (count, 0 = skip)")
    seed: int = Field(0, ge=0, description="seed of the RANSAC and bootstrap random draws (integer, ≥ 0)")


_BLAS = ThreadpoolController()


def _load_kernels() -> None:
    """Compile (or load from numba's on-disk cache) every numba kernel on a tiny synthetic pair of
    views of the types the frames bring (ToF: float32 points and confidence, writable rays;
    RGB-D: read-only rays), so that the first frames do not pay for it."""
    h = w = 16
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    depth = (1.5 + 0.01 * u + 0.02 * v).astype(np.float32)  # a tilted plane
    intrinsics = Intrinsics(w, h, 16.0, 16.0, 7.5, 7.5)
    rays = np.stack([(u - 7.5) / 16, (v - 7.5) / 16, np.ones_like(u)], axis=2)
    tof = Frame(index=0, timestamp=0.0, intrinsics=intrinsics, amplitude=np.ones((h, w), np.float32),
                points=rays * depth[..., None], confidence=np.ones((h, w), np.float32))
    rgbd = Frame(index=0, timestamp=0.0, intrinsics=intrinsics, color=np.zeros((h, w, 3), np.uint8), depth=depth)
    for frame in (tof, rgbd):
        view = build_view(frame, ViewSettings())
        samples = surface_samples(view, 100, 0.05)
        source, _ = source_points(samples, np.array([[0.0, 0.0], [15.0, 0.0], [8.0, 15.0]]), 50, 0.0, 0.0)
        point_to_plane_icp(source, samples, np.eye(4), iterations=1)
        feature_points(view, np.array([[4.5, 4.5]]), 0.03)
    p = samples.points[:12]
    T = ransac_arun(p, p, np.random.default_rng(0), iterations=32, min_inliers=4)
    bootstrap_sigmas(p, p, np.random.default_rng(0), draws=5)
    ratio_matches(np.eye(3, 128, dtype=np.float32), np.eye(4, 128, dtype=np.float32))
    so3_log(T.T[:3, :3])  # a strided 3×3 slice, the layout the motion and bootstrap code pass


@dataclass
class _Keyframe:
    view: View
    node: int


class VroFicpEstimator(Estimator):
    __doc__ = __doc__
    name = "vro-ficp"
    Config = VroFicpConfig
    uses = ("color", "depth", "amplitude", "confidence", "points")
    provides = ("pose", "pose_information", "tracking")

    def open(self) -> None:
        _load_kernels()
        c = self.config
        self._view_settings = ViewSettings(c.intensity_sigma_px, c.range_sigma_px, c.edge_fraction, c.min_confidence, c.min_range_m, c.max_range_m)
        self._motion = MotionSettings(
            ratio=c.ratio,
            ransac_threshold_m=c.ransac_threshold_m,
            ransac_iterations=c.ransac_iterations,
            ransac_confidence=c.ransac_confidence,
            min_inliers=c.min_inliers,
            min_inlier_ratio=c.min_inlier_ratio,
            icp=c.icp,
            icp_source_points=c.icp_source_points,
            icp_samples=c.icp_samples,
            edge_fraction=c.edge_fraction,
            icp_max_distance_m=c.icp_max_distance_m,
            icp_huber_m=c.icp_huber_m,
            icp_iterations=c.icp_iterations,
            min_hull_fraction=c.min_hull_fraction,
            min_hull_conditioning=c.min_hull_conditioning,
            icp_min_conditioning=c.icp_min_conditioning,
            icp_min_overlap=c.icp_min_overlap,
            icp_max_rmse_m=c.icp_max_rmse_m,
            icp_feature_bound=c.icp_feature_bound,
            bootstrap_draws=c.bootstrap_draws,
            bootstrap_fraction=c.bootstrap_fraction,
            bootstrap_cap=c.bootstrap_cap,
            min_sigma_rot_rad=np.radians(c.min_sigma_rot_deg),
            min_sigma_trans_m=c.min_sigma_trans_m,
        )
        fuse = {"auto": None, "replace": False, "fuse": True}[c.refinement]
        self._motion_rgbd = replace(self._motion, fuse_with_vro=True if fuse is None else fuse)
        self._motion_tof = replace(self._motion, fuse_with_vro=False if fuse is None else fuse)
        self._detector_rgbd = FeatureDetector(c.feature_max_width, c.sift_contrast_threshold or 0.02, c.edge_fraction, 0 if c.max_features is None else c.max_features)
        self._detector_tof = FeatureDetector(c.feature_max_width, c.sift_contrast_threshold or 0.005, c.edge_fraction, 200 if c.max_features is None else c.max_features)
        #: (keyframe edges, keyframe rotation rad) of each modality
        self._keyframing_tof = (2 if c.keyframe_edges is None else c.keyframe_edges, np.radians(c.keyframe_rotation_deg or 8.0))
        self._keyframing_rgbd = (1 if c.keyframe_edges is None else c.keyframe_edges, np.radians(c.keyframe_rotation_deg or 4.0))
        self._rng = np.random.default_rng(c.seed)
        self._graph = PoseGraph(c.isam2_relinearize_threshold, c.isam2_relinearize_skip) if c.pose_graph else None
        self._prev: View | None = None
        self._keyframes: list[_Keyframe] = []
        self._keyframe_count = 1
        self._last_edge: tuple[np.ndarray, np.ndarray] | None = None
        self._dr_pose = np.eye(4)
        self._dead_reckoning: dict[int, tuple[float, np.ndarray]] = {}
        self._methods: Counter[str] = Counter()
        self._kf_attempts = 0
        self._kf_edges = 0

    # -- per frame -------------------------------------------------------------------------
    def process(self, state) -> dict[str, Any]:
        # The small matrix products here run fastest on one BLAS thread; a multi-threaded BLAS
        # on a loaded machine costs tens of ms per call. The limit is lifted on return.
        with _BLAS.limit(limits=1, user_api="blas"):
            return self._process(state)

    def _process(self, state) -> dict[str, Any]:
        view = build_view(state.frame, self._view_settings)
        tof = state.frame.points is not None
        self._motion = self._motion_tof if tof else self._motion_rgbd
        self._detector = self._detector_tof if tof else self._detector_rgbd
        self._keyframing = self._keyframing_tof if tof else self._keyframing_rgbd
        i = view.index
        if self._prev is None:
            return self._first(view)
        prev = self._prev
        prediction = self._last_edge[0] if self._last_edge is not None else np.eye(4)
        m = estimate_motion(prev, view, self._detector, self._motion, self._rng, prediction)
        if m.ok:
            T, sigmas = m.T, m.sigmas
            self._last_edge = (T, sigmas)
            self._methods[m.method] += 1
        else:
            T, sigmas = self._constant_motion()
            self._methods["constant-motion"] += 1
        self._dr_pose = self._dr_pose @ T
        self._dead_reckoning[i] = (view.timestamp, self._dr_pose.copy())
        if self._graph is not None:
            initial = self._graph.estimate(prev.index) @ T
            self._graph.add_node(i, initial)
            self._graph.add_edge(prev.index, i, T, sigmas)
            is_keyframe = self._is_new_keyframe(initial)
            if is_keyframe:
                self._keyframe_edges(view, prev.index)
            self._graph.update()
            pose = self._graph.estimate(i)
        else:
            pose = self._dr_pose.copy()
            is_keyframe = self._is_new_keyframe(pose)
        if is_keyframe:
            self._keyframes.append(_Keyframe(view, i))
            self._keyframe_count += 1
            # frame i−1 may be a keyframe but gets no keyframe edge: keep one more
            del self._keyframes[: -(self._keyframing[0] + 1)]
        self._prev = view
        tracking = Tracking(
            ok=m.ok,
            reason=m.reason if m.ok else f"constant-motion ({m.reason})",
            residual=None if m.residual_m is None else m.residual_m / self.config.icp_huber_m,
            inlier_ratio=m.inlier_ratio,
            keyframe=is_keyframe,
            iterations=m.icp_iterations,
        )
        return {"pose": pose, "pose_information": information_from_sigmas(sigmas), "tracking": tracking}

    def _first(self, view: View) -> dict[str, Any]:
        if self._graph is not None:
            self._graph.add_node(view.index, np.eye(4), prior_sigma=1e-6)
            self._graph.update()
        self._dead_reckoning[view.index] = (view.timestamp, np.eye(4))
        self._keyframes.append(_Keyframe(view, view.index))
        self._prev = view
        return {"pose": np.eye(4), "tracking": Tracking(ok=True, reason="first frame", keyframe=True)}

    def _constant_motion(self) -> tuple[np.ndarray, np.ndarray]:
        """z_(i−2)(i−1) and its σ; before any measurement, identity with σ of 1 rad / 1 m."""
        if self._last_edge is not None:
            return self._last_edge
        return np.eye(4), np.ones(6)

    def _is_new_keyframe(self, pose: np.ndarray) -> bool:
        """Whether a frame at ``pose`` (T_odom_camera) has moved far enough from the newest keyframe."""
        c = self.config
        newest = self._keyframes[-1].node
        newest_pose = self._graph.estimate(newest) if self._graph is not None else self._dead_reckoning[newest][1]
        rel = np.linalg.inv(newest_pose) @ pose
        return bool(np.linalg.norm(rel[:3, 3]) > c.keyframe_translation_m or rotation_angle(rel[:3, :3]) > self._keyframing[1])

    def _keyframe_edges(self, view: View, prev_node: int) -> None:
        """Edges from the most recent keyframes (other than frame i−1) to the new keyframe ``view``."""
        c = self.config
        max_rot = np.radians(c.keyframe_max_sigma_rot_deg)
        for kf in [k for k in reversed(self._keyframes) if k.node != prev_node][: self._keyframing[0]]:
            self._kf_attempts += 1
            m: Measurement = estimate_motion(kf.view, view, self._detector, self._motion, self._rng, allow_icp_only=False)
            if (
                m.ok
                and m.method != "icp"
                and m.sigmas[:3].max() <= max_rot
                and m.sigmas[3:].max() <= c.keyframe_max_sigma_trans_m
                and m.disagreement <= c.keyframe_max_disagreement
            ):
                self._graph.add_edge(kf.node, view.index, m.T, m.sigmas, robust=True)
                self._kf_edges += 1

    # -- end of run ------------------------------------------------------------------------
    def finish(self) -> dict[str, Any]:
        with _BLAS.limit(limits=1, user_api="blas"):
            return self._finish()

    def _finish(self) -> dict[str, Any]:
        report: dict[str, Any] = {
            "frames": len(self._dead_reckoning),
            "measurements": dict(self._methods),
            "keyframes": self._keyframe_count,
            "keyframe_edge_attempts": self._kf_attempts,
            "keyframe_edges": self._kf_edges,
        }
        stamps = [self._dead_reckoning[i][0] for i in sorted(self._dead_reckoning)]
        dr = {i: self._dead_reckoning[i][1] for i in sorted(self._dead_reckoning)}
        path = self.context.path("trajectory_dead_reckoning.tum")
        if path is not None and dr:
            write_trajectory(path, stamps, list(dr.values()))
            report["dead_reckoning_trajectory"] = path.name
        if self._graph is None or not dr:
            return report
        poses = self._graph.optimize_batch(self.config.batch_iterations) if self.config.batch_iterations else {i: self._graph.estimate(i) for i in self._graph.nodes}
        report["graph_edges"] = self._graph.edges
        report["graph_error_dead_reckoning"] = self._graph.error(dr)
        report["graph_error_optimised"] = self._graph.error(poses)
        report["poses"] = poses
        return report
