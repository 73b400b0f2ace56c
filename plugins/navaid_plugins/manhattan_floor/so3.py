"""Rotations: the geodesic angle between two rotation matrices, and a blend between them."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["angle_between_rotations", "blend_rotations"]


def angle_between_rotations(a: np.ndarray, b: np.ndarray) -> float:
    """Geodesic angle (rad) between two rotation matrices."""
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def blend_rotations(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """exp(k·ω) a with exp(ω) = b aᵀ: ``a`` turned the fraction ``k`` (0–1) of the way to ``b``
    along the geodesic (a Kalman update of ``a`` by the measurement ``b`` with gain ``k``)."""
    omega = Rotation.from_matrix(b @ a.T).as_rotvec()
    return Rotation.from_rotvec(k * omega).as_matrix() @ a
