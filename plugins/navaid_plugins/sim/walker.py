"""The closed-loop walker: follows the guidance heading of the previous frame.

Each frame interval dt the walker turns towards the last received ``guidance.heading``
(absolute frame, rad, 0 = +x, counter-clockwise) at a yaw rate limited to ``turn_rate`` (rad/s)
while walking at ``speed`` (m/s), i.e. along a circular arc of constant curvature (radius
speed / turn_rate: 0.64 m at 1 m/s and 90°/s); when the heading is more than 90° away it turns on
the spot instead, as a person told to go back does. It keeps its heading while no guidance has
arrived yet and stops for good once ``guidance.arrived`` is True.
Its body pose is analytic within the current interval, so the IMU sees the true motion.
"""

from __future__ import annotations

import math

__all__ = ["GuidedWalker"]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class GuidedWalker:
    """Body motion driven by :meth:`steer` and :meth:`begin_interval`; ``body(t)`` follows the
    current interval's arc."""

    def __init__(self, x: float, y: float, yaw: float, speed: float, turn_rate: float, dt: float):
        self.speed = speed
        self.turn_rate = turn_rate
        self.dt = dt
        self.heading: float | None = None
        self.arrived = False
        self.duration = math.inf
        # current interval: starts at t0 from (x0, y0, yaw0) with yaw rate w and speed v
        self.t0, self.x0, self.y0, self.yaw0 = 0.0, x, y, yaw
        self.w, self.v = 0.0, 0.0
        #: metres walked up to the end of the current interval
        self.distance = 0.0

    def steer(self, heading: float | None, arrived: bool) -> None:
        """Receive the guidance of the frame just processed."""
        if heading is not None and math.isfinite(heading):
            self.heading = float(heading)
        if arrived:
            self.arrived = True

    def begin_interval(self, t_start: float) -> None:
        """Start the interval [t_start, t_start + dt] from where the previous one ended, turning
        towards the latest heading (or stopping once arrived)."""
        x, y, yaw = self.body(t_start)
        self.t0, self.x0, self.y0, self.yaw0 = t_start, x, y, yaw
        if self.arrived:
            self.v, self.w = 0.0, 0.0
            return
        self.v = self.speed
        if self.heading is None:
            self.w = 0.0
        else:
            err = _wrap(self.heading - yaw)
            self.w = max(-self.turn_rate, min(self.turn_rate, err / self.dt))
            if abs(err) > math.pi / 2:
                self.v = 0.0  # told to go back the way they came, a person turns on the spot
        self.distance += self.v * self.dt

    def body(self, t: float) -> tuple[float, float, float]:
        """Body pose at t (s) on the current interval's arc (extrapolated outside it)."""
        tau = t - self.t0
        yaw = self.yaw0 + self.w * tau
        if abs(self.w) < 1e-9:
            return self.x0 + self.v * tau * math.cos(self.yaw0), self.y0 + self.v * tau * math.sin(self.yaw0), yaw
        r = self.v / self.w
        return (
            self.x0 + r * (math.sin(yaw) - math.sin(self.yaw0)),
            self.y0 - r * (math.cos(yaw) - math.cos(self.yaw0)),
            yaw,
        )

    def walking(self, t: float) -> bool:
        return self.v > 0
