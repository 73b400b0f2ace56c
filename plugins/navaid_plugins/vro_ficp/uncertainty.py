"""Pose-change uncertainty by the bootstrap of CRC paper §IV.B, and the information matrix Ω.

"(1) Compute a pose change using K = min(0.75N, 40) samples randomly drawn from the N
correspondences given by VRO-FICP; (2) Compute 50 pose changes by repeating step (1) and
calculate the standard deviation. Finally, Ω_ij is computed as the inverse of the diagonal matrix
of the pose change uncertainties."

Choices where the paper is vague: the K samples are drawn without replacement (with replacement a
pose from 0.75 N of N points would mostly repeat points); the pose changes are expressed as
GTSAM Pose3 tangents (rotation vector, then translation) relative to their mean, in the body frame,
as the BetweenFactor error is, rather than as X, Y, Z and yaw-pitch-roll (the same to first
order); "the inverse of the diagonal matrix of the pose change uncertainties" is read as the
inverse of the variances; each standard deviation is floored (``min_sigma``) so that Ω stays
finite when the samples agree exactly.
"""

from __future__ import annotations

import numba
import numpy as np

from .geometry import arun_set, make_pose, so3_exp, so3_log

__all__ = ["bootstrap_sample_size", "bootstrap_sigmas", "information_from_sigmas", "fuse"]


def bootstrap_sample_size(n: int, fraction: float = 0.75, cap: int = 40) -> int:
    """K = min(0.75 N, 40), at least 3 (a pose needs three correspondences)."""
    return max(3, min(int(fraction * n), cap))


def bootstrap_sigmas(
    p: np.ndarray,
    q: np.ndarray,
    rng: np.random.Generator,
    draws: int = 50,
    fraction: float = 0.75,
    cap: int = 40,
    min_sigma: tuple[float, float] = (1e-4, 1e-4),
) -> np.ndarray:
    """(6,) standard deviations (rad ×3, m ×3) of T_ref_cur from N ≥ 4 inlier correspondences
    p (ref) ↔ q (cur), each (N, 3) in metres. ``min_sigma`` = (rotation rad, translation m)."""
    k = bootstrap_sample_size(len(p), fraction, cap)
    sigma = _bootstrap(np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64), rng, draws, k)
    floor = np.array([min_sigma[0]] * 3 + [min_sigma[1]] * 3)
    return np.maximum(sigma, floor)


@numba.njit(cache=True, nogil=True)
def _bootstrap(p: np.ndarray, q: np.ndarray, rng: np.random.Generator, draws: int, k: int) -> np.ndarray:
    """(6,) sample standard deviations of the Arun fits of ``draws`` sets of ``k`` distinct
    correspondences (the first k of a random permutation: the argsort of uniform draws from
    ``rng``, the same stream as NumPy's), as right-perturbation tangents (ω, v) relative to the
    first draw's pose (the standard deviation removes their mean); one compiled call, GIL
    released."""
    keys = rng.random((draws, p.shape[0]))
    P = np.empty((k, 3))
    Q = np.empty((k, 3))
    xi = np.empty((draws, 6))
    R0 = np.eye(3)
    t0 = np.zeros(3)
    for d in range(draws):
        idx = np.argsort(keys[d])[:k]
        for m in range(k):
            P[m] = p[idx[m]]
            Q[m] = q[idx[m]]
        R, t = arun_set(P, Q)
        if d == 0:
            R0, t0 = R, t
        xi[d, :3] = so3_log(R0.T @ R)
        xi[d, 3:] = R0.T @ (t - t0)
    sigma = np.empty(6)
    for c in range(6):
        m = xi[:, c].mean()
        sigma[c] = np.sqrt(np.sum((xi[:, c] - m) ** 2) / (draws - 1))
    return sigma


def information_from_sigmas(sigmas: np.ndarray) -> np.ndarray:
    """Ω = diag(σ²)⁻¹ (6×6), rotation first then translation."""
    return np.diag(1.0 / np.asarray(sigmas, dtype=np.float64) ** 2)


def fuse(T_a: np.ndarray, sigmas_a: np.ndarray, T_b: np.ndarray, omega_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Information-weighted combination of two estimates of the same pose change.

    ``T_a`` with diagonal standard deviations ``sigmas_a`` (the VRO estimate and its bootstrap σ)
    and ``T_b`` with a full 6×6 information matrix ``omega_b`` (FICP's, possibly singular along
    directions its surfaces leave free), both in right-perturbation tangent coordinates. Returns
    T = T_a·exp(ξ), ξ = (Ω_a + Ω_b)⁻¹ Ω_b log(T_a⁻¹ T_b), and the σ of the combination,
    sqrt(diag((Ω_a + Ω_b)⁻¹)). The two are treated as independent (they come from different
    data: feature correspondences vs. dense surfaces), a choice the paper does not make.
    """
    D = np.linalg.inv(T_a) @ T_b
    xi_b = np.concatenate([so3_log(D[:3, :3]), D[:3, 3]])
    omega = np.diag(1.0 / np.asarray(sigmas_a) ** 2) + omega_b
    cov = np.linalg.inv(omega)
    xi = cov @ (omega_b @ xi_b)
    return T_a @ make_pose(so3_exp(xi[:3]), xi[3:]), np.sqrt(np.diag(cov))
