"""The pose change between two views by VRO-FICP, with its bootstrap uncertainty.

``estimate_motion(ref, cur, ...)`` returns T_ref_cur (maps current-view coordinates into the
reference view) as a :class:`Measurement`:

1. VRO: ratio-test matches of the two views' SIFT features, RANSAC + Arun SVD on their 3D points.
2. Uncertainty of VRO: the bootstrap (K = min(0.75 N, 40), 50 draws) over the N inliers.
3. FICP: point-to-plane ICP from the VRO estimate on the current view's points inside the convex
   hull of the inlier features (all points when the hull is too small or degenerate:
   feature-sparse views). An ICP result is discarded when too few points overlap
   (``icp_min_overlap``), its RMS residual exceeds ``icp_max_rmse_m``, or it leaves the
   features' RMS 3D residual above ``icp_feature_bound`` × the RANSAC bound. Otherwise FICP either replaces VRO's estimate (``fuse_with_vro`` False:
   the paper's refinement; the σ stay the bootstrap's) or the two are combined by their
   information (``fuse_with_vro`` True, :func:`~.uncertainty.fuse`): the bootstrap Ω of VRO and FICP's
   Gauss–Newton Ω scaled to the bootstrap's sample size, per direction. The paper does not say
   how the two are weighed; the estimator fuses on RGB-D frames and replaces on ToF frames (see
   its ``refinement`` option for the measurements behind that choice).

When VRO fails (too few inliers) and ``allow_icp_only`` is set, ICP alone runs on all points from
the caller's prediction (constant motion); it counts as success only when most points overlap
and the residual is small; its σ come from the Gauss–Newton information scaled to the bootstrap's
sample size (see :meth:`~.ficp.IcpResult.information_right`), as there are no correspondences to
resample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .features import FeatureDetector, ratio_matches
from .ficp import point_to_plane_icp, source_points, surface_samples
from .geometry import so3_log, transform_points
from .uncertainty import bootstrap_sigmas, fuse
from .view import View
from .vro import ransac_arun

__all__ = ["Measurement", "MotionSettings", "estimate_motion"]


@dataclass(frozen=True)
class MotionSettings:
    """Parameters of one VRO-FICP estimate (see the estimator's Config for their meanings)."""

    ratio: float = 0.8
    ransac_threshold_m: float = 0.03
    ransac_iterations: int = 200
    ransac_confidence: float = 0.999
    min_inliers: int = 10
    min_inlier_ratio: float = 0.2
    icp: bool = True
    fuse_with_vro: bool = True
    edge_fraction: float = 0.03
    icp_source_points: int = 1500
    icp_samples: int = 6000
    icp_max_distance_m: float = 0.05
    icp_huber_m: float = 0.01
    icp_iterations: int = 12
    min_hull_fraction: float = 0.15
    min_hull_conditioning: float = 1e-2
    icp_min_conditioning: float = 3e-3
    icp_min_overlap: float = 0.6
    icp_max_rmse_m: float = 0.015
    icp_feature_bound: float = 1.0
    bootstrap_draws: int = 50
    bootstrap_fraction: float = 0.75
    bootstrap_cap: int = 40
    min_sigma_rot_rad: float = 1e-4
    min_sigma_trans_m: float = 1e-4


@dataclass
class Measurement:
    """A pose change T_ref_cur and how it was obtained.

    ``ok`` False: no estimate (``reason`` says why; ``T`` and ``sigmas`` are None).
    ``method``: ``vro-ficp``, ``vro`` (ICP rejected/disabled), ``vro-icp`` (feature-sparse
    fallback: ICP on all points) or ``icp`` (no VRO; ICP alone from the prediction).
    ``sigmas`` (6,) = (rotation rad ×3, translation m ×3) standard deviations.
    ``inliers``/``matches``: VRO counts; ``residual_m``: final RMS residual (ICP point-to-plane,
    or the VRO inliers' 3D residual); ``icp_iterations``; ``disagreement``: the Mahalanobis
    distance² between the VRO estimate and ``T`` under VRO's bootstrap σ (0 without FICP).
    """

    ok: bool
    T: np.ndarray | None = None
    sigmas: np.ndarray | None = None
    method: str = ""
    reason: str = ""
    inliers: int = 0
    matches: int = 0
    residual_m: float | None = None
    icp_iterations: int = 0
    disagreement: float = 0.0

    @property
    def inlier_ratio(self) -> float:
        return self.inliers / self.matches if self.matches else 0.0


def _feature_rmse(T: np.ndarray, p: np.ndarray, q: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((p - transform_points(T, q)) ** 2, axis=1))))


def _icp_acceptable(result, s: MotionSettings) -> bool:
    return result is not None and result.overlap >= s.icp_min_overlap and result.rmse_m <= s.icp_max_rmse_m


def _icp(ref: View, cur: View, hull_pixels, T0, s: MotionSettings):
    target = surface_samples(ref, s.icp_samples, s.edge_fraction)
    source, used_hull = source_points(
        surface_samples(cur, s.icp_samples, s.edge_fraction), hull_pixels, s.icp_source_points, s.min_hull_fraction, s.min_hull_conditioning
    )
    if len(source) < 20 or len(target.points) < 20:
        return None, used_hull
    result = point_to_plane_icp(
        source, target, T0, s.icp_max_distance_m, s.icp_huber_m, s.icp_iterations, s.icp_min_conditioning
    )
    return result, used_hull


def estimate_motion(
    ref: View,
    cur: View,
    detector: FeatureDetector,
    settings: MotionSettings,
    rng: np.random.Generator,
    prediction: np.ndarray | None = None,
    allow_icp_only: bool = True,
) -> Measurement:
    """VRO-FICP estimate of T_ref_cur; ``prediction`` (T_ref_cur guess) seeds the ICP-only fallback."""
    s = settings
    fa, fb = detector.detect(ref), detector.detect(cur)
    pairs = ratio_matches(fb.descriptors, fa.descriptors, s.ratio)
    p = fa.points[pairs[:, 1]]
    q = fb.points[pairs[:, 0]]
    vro = ransac_arun(p, q, rng, s.ransac_threshold_m, s.ransac_iterations, s.min_inliers, s.ransac_confidence)
    matches = len(pairs)
    vro_ok = vro.T is not None and vro.count >= s.min_inlier_ratio * matches
    if vro_ok:
        inl = vro.inliers
        sigmas = bootstrap_sigmas(
            p[inl], q[inl], rng, s.bootstrap_draws, s.bootstrap_fraction, s.bootstrap_cap,
            (s.min_sigma_rot_rad, s.min_sigma_trans_m),
        )
        T, method, residual, iters = vro.T, "vro", vro.rmse_m, 0
        vro_sigmas = sigmas
        if s.icp:
            result, used_hull = _icp(ref, cur, fb.pixels[pairs[inl, 0]], vro.T, s)
            if _icp_acceptable(result, s) and _feature_rmse(result.T, p[inl], q[inl]) <= s.icp_feature_bound * s.ransac_threshold_m:
                if s.fuse_with_vro:
                    T, sigmas = fuse(vro.T, sigmas, result.T, result.information_right(s.bootstrap_cap))
                else:
                    T = result.T
                method = "vro-ficp" if used_hull else "vro-icp"
                residual, iters = result.rmse_m, result.iterations
        D = np.linalg.inv(vro.T) @ T
        z = np.concatenate([so3_log(D[:3, :3]), D[:3, 3]]) / vro_sigmas
        return Measurement(True, T, sigmas, method, "", vro.count, matches, residual, iters, float(z @ z))
    reason = f"vro: {vro.count} inliers of {matches} matches"
    if not (allow_icp_only and s.icp and prediction is not None):
        return Measurement(False, method="", reason=reason, inliers=vro.count, matches=matches)
    result, _ = _icp(ref, cur, None, prediction, s)
    if not _icp_acceptable(result, s):
        why = "no overlap" if result is None else f"overlap {result.overlap:.2f}, rmse {result.rmse_m * 1e3:.1f} mm"
        return Measurement(False, reason=f"{reason}; icp: {why}", inliers=vro.count, matches=matches)
    # directions the surfaces leave free get the information of a 1 rad / 1 m standard deviation
    cov = np.linalg.inv(result.information_right(s.bootstrap_cap) + np.eye(6))
    floor = np.array([s.min_sigma_rot_rad] * 3 + [s.min_sigma_trans_m] * 3)
    sigmas = np.maximum(np.sqrt(np.diag(cov)), floor)
    return Measurement(True, result.T, sigmas, "icp", reason, vro.count, matches, result.rmse_m, result.iterations)
