"""The user's pose in a steady absolute frame, from the odometry and the Manhattan orientation.

``world_from_camera`` (T_abs_camera) comes from the Manhattan estimator as A·P with P the odometry
``pose`` (T_odom_camera) and A = T_abs_odom re-estimated from time to time. Two things in it are
not movements of the user, and the guard takes them out:

* a re-estimate of A rotates the whole odometry path about the absolute origin: a 2° correction
  8 m from the start moves the position by 0.28 m in one frame. The guard dead-reckons instead:
  each odometry step P_{k−1}⁻¹·P_k is mapped by the current A, so a new A turns the steps that
  follow and not the way already walked;
* a jump of A by tens of degrees (a mis-detected vanishing point, a relabelled Manhattan axis) is
  not something the user did: a person walking does not turn the building. A rotation of A by
  more than ``max_jump_deg`` from the last accepted one is not accepted; the last accepted A is
  held until the estimate comes back within ``max_jump_deg``.

The guarded pose is T_guard_camera = [R_A·R_P | p_k] with p_k = p_{k−1} + R_A·(t_{P,k} − t_{P,k−1});
C = T_guard_camera·world_from_camera⁻¹ maps the upstream absolute frame's positions, polygons and
planes of this frame into the guarded one.

Interpretation choice (neither paper has it): the first frame's A and position are trusted (the
absolute frame is defined by the first view, helmet paper §3.2); without a pose there is nothing
to dead-reckon and the upstream pose is used as it is.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["AbsoluteFrameGuard"]


def rotation_angle(R: np.ndarray) -> float:
    """Angle (rad) of the 3×3 rotation ``R``."""
    return math.acos(float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


class AbsoluteFrameGuard:
    """Dead-reckoned pose in a steady absolute frame; see the module docstring."""

    def __init__(self, max_jump_deg: float = 10.0):
        self.max_jump = math.radians(max_jump_deg)
        self.A: np.ndarray | None = None  # accepted T_abs_odom (rotation used)
        self.pose: np.ndarray | None = None  # previous odometry pose
        self.position: np.ndarray | None = None  # guarded camera position (3,), absolute frame
        self.held_frames = 0

    def correction(self, world_from_camera: np.ndarray, pose: np.ndarray | None) -> np.ndarray:
        """C (4×4, T_guard_abs) for this frame; the guarded pose is C·world_from_camera."""
        W = np.asarray(world_from_camera, float)
        if pose is None:
            return np.eye(4)
        P = np.asarray(pose, float)
        A = W @ np.linalg.inv(P)
        if self.A is None:
            self.A, self.pose, self.position = A, P, W[:3, 3].copy()
            return np.eye(4)
        if rotation_angle(A[:3, :3] @ self.A[:3, :3].T) <= self.max_jump:
            self.A = A
        else:
            self.held_frames += 1
        self.position = self.position + self.A[:3, :3] @ (P[:3, 3] - self.pose[:3, 3])
        self.pose = P
        guarded = np.eye(4)
        guarded[:3, :3] = self.A[:3, :3] @ P[:3, :3]
        guarded[:3, 3] = self.position
        return guarded @ np.linalg.inv(W)
