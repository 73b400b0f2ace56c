"""Visual Range Odometry: RANSAC over 3-point samples + Arun's SVD (CRC paper §IV.A).

Given matched 3D feature points p_i (reference view) and q_i (current view), find R, T with
p_i ≈ R q_i + T, rejecting wrong matches. Hypotheses come from random minimal samples of three
correspondences solved in batches of :data:`BATCH`; the one with most inliers (3D residual
‖p − Rq − T‖ below ``threshold_m``) is refitted on its inliers and the inlier set recomputed,
twice. Sampling stops early once the best inlier fraction w makes a clean sample all but certain:
after n hypotheses with (1 − w³)ⁿ < 1 − ``confidence`` (Fischler & Bolles 1981), at most
``iterations``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import arun, arun_batch, make_pose

__all__ = ["VroResult", "ransac_arun", "BATCH"]

#: hypotheses drawn and scored together (one vectorised batch)
BATCH = 32


@dataclass
class VroResult:
    """``T`` = T_ref_cur (4×4) or None when no hypothesis reached ``min_inliers``;
    ``inliers`` (N,) bool; ``rmse_m`` the inliers' RMS 3D residual."""

    T: np.ndarray | None
    inliers: np.ndarray
    rmse_m: float

    @property
    def count(self) -> int:
        return int(self.inliers.sum())


def _residuals(T: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.linalg.norm(p - q @ T[:3, :3].T - T[:3, 3], axis=1)


def _required_hypotheses(inlier_fraction: float, confidence: float) -> float:
    """Hypotheses needed to draw one all-inlier 3-point sample with probability ``confidence``."""
    w3 = inlier_fraction**3
    if w3 >= 1.0:
        return 1.0
    if w3 <= 0.0:
        return float("inf")
    return float(np.log(1.0 - confidence) / np.log(1.0 - w3))


def _score(p: np.ndarray, q: np.ndarray, samples: np.ndarray, threshold_m: float):
    """Arun fits of the non-degenerate ``samples`` (B, 3) and their inlier counts."""
    P = p[samples]
    Q = q[samples]
    # reject degenerate (near-collinear) samples: the triangle area must be ≥ 1 cm²
    area = np.linalg.norm(np.cross(Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]), axis=1)
    good = area > 2e-4
    if not good.any():
        return None
    R, T = arun_batch(P[good], Q[good])
    diff = np.matmul(q[None], np.swapaxes(R, 1, 2)) + (T[:, None, :] - p[None])
    counts = (np.einsum("bni,bni->bn", diff, diff) < threshold_m**2).sum(axis=1)
    return R, T, counts


def ransac_arun(
    p: np.ndarray,
    q: np.ndarray,
    rng: np.random.Generator,
    threshold_m: float = 0.03,
    iterations: int = 200,
    min_inliers: int = 8,
    confidence: float = 0.999,
) -> VroResult:
    """RANSAC + SVD estimate of T_ref_cur from (N, 3) correspondences p (ref) ↔ q (cur)."""
    n = len(p)
    none = VroResult(None, np.zeros(n, dtype=bool), float("inf"))
    if n < max(3, min_inliers):
        return none
    best_count, best_R, best_T = -1, None, None
    drawn = 0
    while drawn < min(iterations, _required_hypotheses(max(best_count, 0) / n, confidence)):
        batch = min(BATCH, iterations - drawn)
        drawn += batch
        samples = rng.integers(0, n, size=(batch, 3))
        samples = samples[(samples[:, 0] != samples[:, 1]) & (samples[:, 0] != samples[:, 2]) & (samples[:, 1] != samples[:, 2])]
        scored = _score(p, q, samples, threshold_m) if len(samples) else None
        if scored is None:
            continue
        R, T, counts = scored
        k = int(np.argmax(counts))
        if counts[k] > best_count:
            best_count, best_R, best_T = int(counts[k]), R[k], T[k]
    if best_count < max(3, min_inliers):
        return none
    model = make_pose(best_R, best_T)
    inliers = _residuals(model, p, q) < threshold_m
    for _ in range(2):
        if inliers.sum() < 3:
            return none
        model = arun(p[inliers], q[inliers])
        inliers = _residuals(model, p, q) < threshold_m
    if inliers.sum() < min_inliers:
        return none
    res = _residuals(model, p[inliers], q[inliers])
    return VroResult(model, inliers, float(np.sqrt(np.mean(res**2))))
