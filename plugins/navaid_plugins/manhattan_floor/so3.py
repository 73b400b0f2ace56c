"""Rotations: the exponential map of so(3) (Rodrigues) and the cross-product matrix [ω]×."""

from __future__ import annotations

import numpy as np

__all__ = ["skew", "exp_so3", "angle_between_rotations"]


def skew(w: np.ndarray) -> np.ndarray:
    """[ω]×, the 3×3 matrix with [ω]× v = ω × v."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_so3(w: np.ndarray) -> np.ndarray:
    """R = exp([ω]×) for ω ∈ so(3) (rad, axis × angle)."""
    theta = float(np.linalg.norm(w))
    K = skew(w)
    if theta < 1e-9:
        return np.eye(3) + K
    return np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * (K @ K)


def angle_between_rotations(a: np.ndarray, b: np.ndarray) -> float:
    """Geodesic angle (rad) between two rotation matrices."""
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
