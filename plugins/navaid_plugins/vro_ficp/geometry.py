"""Rigid-body geometry for VRO-FICP: Arun's SVD fit, SO(3)/SE(3) exponential and logarithm.

Poses are 4×4 float64 ``T_a_b`` (maps b coordinates into a). Tangent vectors are ordered as
GTSAM's Pose3 orders them: rotation ω (rad) first, then translation v (m).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "arun",
    "arun_set",
    "make_pose",
    "transform_points",
    "so3_exp",
    "so3_log",
    "adjoint",
    "rotation_angle",
]


@numba.njit(cache=True, nogil=True)
def arun_set(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares R (3×3), T (3,) with p_k ≈ R q_k + T for one set of (K, 3) float64 points
    (Arun et al. 1987; the SVD reflection case corrected as Umeyama 1991 does): the CRC paper's
    eq. (1), e² = Σ‖p_i − R q_i − T‖². Compiled, for the RANSAC and bootstrap kernels that fit
    inside their own loops."""
    K = p.shape[0]
    pm = np.zeros(3)
    qm = np.zeros(3)
    for k in range(K):
        for i in range(3):
            pm[i] += p[k, i]
            qm[i] += q[k, i]
    pm /= K
    qm /= K
    H = np.zeros((3, 3))
    for k in range(K):
        for i in range(3):
            qi = q[k, i] - qm[i]
            for j in range(3):
                H[i, j] += qi * (p[k, j] - pm[j])  # Σ q' p'ᵀ
    U, _, Vt = np.linalg.svd(H)
    V = Vt.T
    D = np.eye(3)
    D[2, 2] = -1.0 if np.linalg.det(V @ U.T) < 0 else 1.0
    R = V @ D @ U.T
    return R, pm - R @ qm


def arun(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """4×4 T_p_q minimising Σ‖p_i − (R q_i + T)‖² for N×3 point sets (N ≥ 3, not collinear)."""
    R, T = arun_set(np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64))
    return make_pose(R, T)


def make_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4×4 pose from a 3×3 rotation and a 3-vector translation (m)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """N×3 points mapped by the 4×4 pose T (float64)."""
    return points @ T[:3, :3].T + T[:3, 3]


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` (rad), Rodrigues' formula."""
    w = np.asarray(w, dtype=np.float64)
    theta = float(np.linalg.norm(w))
    K = _hat(w)
    if theta < 1e-9:
        return np.eye(3) + K
    return np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * (K @ K)


@numba.njit(cache=True, nogil=True)
def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of a 3×3 rotation with angle below π (compiled: the bootstrap
    kernel calls it too)."""
    cos = min(1.0, max(-1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0))
    theta = np.arccos(cos)
    sin = np.sin(theta)
    scale = theta / (2.0 * sin) if sin > 1e-9 else 0.5
    return np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) * scale


def adjoint(T: np.ndarray) -> np.ndarray:
    """6×6 adjoint of T for (ω, v) ordered tangents: Ad_T ξ = log(T exp(ξ) T⁻¹)."""
    R, t = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = _hat(t) @ R
    return A


def rotation_angle(R: np.ndarray) -> float:
    """Angle (rad) of a 3×3 rotation."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
