"""Estimator plugin ``pose-drift``: injects systematic odometry drift, for robustness studies.

Placed after an odometry estimator, it replaces each frame's ``pose`` by a drifted one: every
increment ΔT = P_{k−1}⁻¹ P_k keeps its rotation, its translation is scaled by (1 + ``scale``), and a
yaw of ``yaw_deg_per_10m`` per 10 m travelled is added about the odometry frame's vertical. The
odometry frame is the first camera frame, whose vertical is the camera's −y axis tilted by its
pitch; this plugin takes −y as the vertical (the choice the paper leaves open; a 15° pitch turns
2% of the yaw into roll). Downstream plugins (Manhattan floor, guidance) see only the drifted pose.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from navaid import Estimator, PluginConfig, hookimpl

__all__ = ["PoseDrift"]


class PoseDriftConfig(PluginConfig):
    scale: float = Field(0.03, ge=-0.5, le=0.5, description="translation scale error (fraction: 0.03 = 3 % too long), -0.5 to 0.5")
    yaw_deg_per_10m: float = Field(2.0, ge=-90, le=90, description="yaw drift per 10 m travelled (deg, counter-clockwise seen from above), -90 to 90")


def _yaw_about_minus_y(angle: float) -> np.ndarray:
    """Rotation by ``angle`` (rad, counter-clockwise seen from above) about the camera's −y axis."""
    c, s = math.cos(angle), math.sin(angle)
    # up is −y; x right, z forward: a left (CCW from above) turn takes z towards −x
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


class PoseDrift(Estimator):
    """Adds a translation scale error and distance-proportional yaw drift to the upstream pose."""

    name = "pose-drift"
    Config = PoseDriftConfig
    needs = ("pose",)
    provides = ("pose",)

    def open(self) -> None:
        self._last: np.ndarray | None = None
        self._position = np.zeros(3)
        self._yaw = 0.0

    def process(self, state):
        """D_k.t = D_{k-1}.t + (1 + scale)·Y(ψ_k)(P_k.t − P_{k-1}.t), D_k.R = Y(ψ_k)·P_k.R with
        ψ_k growing by ``yaw_deg_per_10m`` per 10 m of the true path."""
        P = np.asarray(state.pose, float)
        if self._last is None:
            self._last = P
            self._position = P[:3, 3].copy()
            return {"pose": P.copy()}
        step = P[:3, 3] - self._last[:3, 3]
        self._last = P
        self._yaw += math.radians(self.config.yaw_deg_per_10m) * float(np.linalg.norm(step)) / 10.0
        Y = _yaw_about_minus_y(self._yaw)
        self._position = self._position + (1.0 + self.config.scale) * (Y @ step)
        out = np.eye(4)
        out[:3, :3] = Y @ P[:3, :3]
        out[:3, 3] = self._position
        return {"pose": out}


@hookimpl
def navaid_register_plugins(register):
    register(PoseDrift)
