"""Guard of the absolute frame against jumps of the upstream orientation estimate.

``world_from_camera`` (T_abs_camera) comes from the Manhattan estimator as A·P with P the odometry
``pose`` (T_odom_camera) and A = T_abs_odom re-estimated from time to time. A legitimate
re-estimation corrects the odometry's slow yaw drift (a few degrees); a jump of tens of degrees
between two re-estimations (a mis-detected vanishing point, a relabelled Manhattan axis) is not
something the user did: a person walking does not turn the building. The guard keeps its own
A_guard: it follows the upstream A while the two differ by at most ``max_jump_deg`` and holds the
last accepted one otherwise, and gives the correction C = A_guard·A⁻¹ (T_guard_abs) that maps the
upstream absolute frame's poses, polygons and planes into the guarded one.

Interpretation choice (neither paper has it): the first frame's A is trusted (the absolute frame is
defined by the first view, helmet paper §3.2); without a pose there is nothing to check against
and the correction is the identity.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["AbsoluteFrameGuard"]


def rotation_angle(R: np.ndarray) -> float:
    """Angle (rad) of the 3×3 rotation ``R``."""
    return math.acos(float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


class AbsoluteFrameGuard:
    """Holds T_abs_odom steady across implausible jumps; see the module docstring."""

    def __init__(self, max_jump_deg: float = 10.0):
        self.max_jump = math.radians(max_jump_deg)
        self.A: np.ndarray | None = None  # accepted T_abs_odom
        self.held_frames = 0

    def correction(self, world_from_camera: np.ndarray, pose: np.ndarray | None) -> np.ndarray:
        """C (4×4, T_guard_abs) for this frame: identity while the upstream A is accepted."""
        if pose is None:
            return np.eye(4)
        A = np.asarray(world_from_camera, float) @ np.linalg.inv(np.asarray(pose, float))
        if self.A is None or rotation_angle(A[:3, :3] @ self.A[:3, :3].T) <= self.max_jump:
            self.A = A
            return np.eye(4)
        self.held_frames += 1
        return self.A @ np.linalg.inv(A)
