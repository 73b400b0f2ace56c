"""Visual Range Odometry: RANSAC over 3-point samples + Arun's SVD (CRC paper §IV.A).

Given matched 3D feature points p_i (reference view) and q_i (current view), find R, T with
p_i ≈ R q_i + T, rejecting wrong matches. Hypotheses come from random minimal samples of three
correspondences solved in batches of :data:`BATCH`; the one with most inliers (3D residual
‖p − Rq − T‖ below ``threshold_m``) is refitted on its inliers and the inlier set recomputed,
twice. Sampling stops early once the best inlier fraction w makes a clean sample all but certain:
after n hypotheses with (1 − w³)ⁿ < 1 − ``confidence`` (Fischler & Bolles 1981), at most
``iterations``. The whole loop, random draws included (numba's Generator support draws the same
stream as NumPy's), is one compiled call that releases the GIL: in the realtime pipeline every
release and re-acquisition of the GIL may wait for another stage's thread (up to the
interpreter's switch interval), so fewer, longer GIL-free calls are cheaper than many short ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .geometry import arun_set, make_pose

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


@numba.njit(cache=True)
def _required_hypotheses(inlier_fraction: float, confidence: float) -> float:
    """Hypotheses needed to draw one all-inlier 3-point sample with probability ``confidence``."""
    w3 = inlier_fraction**3
    if w3 >= 1.0:
        return 1.0
    if w3 <= 0.0:
        return np.inf
    return np.log(1.0 - confidence) / np.log(1.0 - w3)


@numba.njit(cache=True, nogil=True)
def _inlier_count(R: np.ndarray, T: np.ndarray, p: np.ndarray, q: np.ndarray, threshold2: float) -> int:
    count = 0
    for k in range(p.shape[0]):
        d2 = 0.0
        for i in range(3):
            e = R[i, 0] * q[k, 0] + R[i, 1] * q[k, 1] + R[i, 2] * q[k, 2] + T[i] - p[k, i]
            d2 += e * e
        count += d2 < threshold2
    return count


@numba.njit(cache=True, nogil=True)
def _best_of_batch(p: np.ndarray, q: np.ndarray, samples: np.ndarray, threshold_m: float) -> tuple[int, np.ndarray, np.ndarray]:
    """(inlier count, R, T) of the Arun fit with most inliers (the first on ties) among the
    ``samples`` (B, 3) whose three indices differ and whose current-view triangle has an area of
    at least 1 cm² (near-collinear samples are degenerate); count −1 when none qualifies."""
    best, best_R, best_T = -1, np.eye(3), np.zeros(3)
    P = np.empty((3, 3))
    Q = np.empty((3, 3))
    for b in range(samples.shape[0]):
        i, j, k = samples[b, 0], samples[b, 1], samples[b, 2]
        if i == j or i == k or j == k:
            continue
        u = q[j] - q[i]
        v = q[k] - q[i]
        cx, cy, cz = u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]
        if np.sqrt(cx * cx + cy * cy + cz * cz) <= 2e-4:
            continue
        for m, idx in enumerate((i, j, k)):
            P[m] = p[idx]
            Q[m] = q[idx]
        R, T = arun_set(P, Q)
        count = _inlier_count(R, T, p, q, threshold_m * threshold_m)
        if count > best:
            best, best_R, best_T = count, R, T
    return best, best_R, best_T


@numba.njit(cache=True, nogil=True)
def _refine(p: np.ndarray, q: np.ndarray, R: np.ndarray, T: np.ndarray, threshold_m: float, min_inliers: int):
    """The hypothesis refitted on its inliers twice: (ok, R, T, inliers, inliers' RMS residual m);
    not ok when fewer than 3 inliers remain to refit on, or fewer than ``min_inliers`` at the end."""
    n = p.shape[0]
    inliers = np.zeros(n, dtype=np.bool_)
    residual = np.empty(n)
    for rnd in range(3):
        if rnd > 0:
            if inliers.sum() < 3:
                return False, R, T, inliers, np.inf
            R, T = arun_set(p[inliers], q[inliers])
        for k in range(n):
            d2 = 0.0
            for i in range(3):
                e = p[k, i] - (R[i, 0] * q[k, 0] + R[i, 1] * q[k, 1] + R[i, 2] * q[k, 2]) - T[i]
                d2 += e * e
            residual[k] = np.sqrt(d2)
            inliers[k] = residual[k] < threshold_m
    count = inliers.sum()
    if count < min_inliers:
        return False, R, T, inliers, np.inf
    return True, R, T, inliers, np.sqrt(np.sum(residual[inliers] ** 2) / count)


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
    p = np.ascontiguousarray(p, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    ok, R, T, inliers, rmse = _ransac(p, q, rng, threshold_m, iterations, min_inliers, confidence)
    if not ok:
        return none
    return VroResult(make_pose(R, T), inliers, float(rmse))


@numba.njit(cache=True, nogil=True)
def _ransac(p: np.ndarray, q: np.ndarray, rng: np.random.Generator, threshold_m: float, iterations: int, min_inliers: int, confidence: float):
    """The whole RANSAC of :func:`ransac_arun` in one compiled call (GIL released): batches of
    :data:`BATCH` samples drawn from ``rng`` (the same stream as NumPy's ``rng.integers``) until
    the adaptive bound or ``iterations``, then :func:`_refine`; (ok, R, T, inliers, rmse)."""
    n = p.shape[0]
    best_count, best_R, best_T = -1, np.eye(3), np.zeros(3)
    drawn = 0
    while drawn < min(iterations, _required_hypotheses(max(best_count, 0) / n, confidence)):
        batch = min(BATCH, iterations - drawn)
        drawn += batch
        count, R, T = _best_of_batch(p, q, rng.integers(0, n, size=(batch, 3)), threshold_m)
        if count > best_count:
            best_count, best_R, best_T = count, R, T
    if best_count < max(3, min_inliers):
        return False, best_R, best_T, np.zeros(n, dtype=np.bool_), np.inf
    return _refine(p, q, best_R, best_T, threshold_m, min_inliers)
