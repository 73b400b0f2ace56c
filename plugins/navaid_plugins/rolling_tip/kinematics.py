"""The Active Rolling Tip's kinematics (CRC paper §II) and the cane's attitude from its IMU.

With the rolling tip of radius ``r`` driven through a gearhead of reduction ``C`` and the cane of
length ``L`` held at pitch θ (angle between the shaft and the floor), a motor-shaft rotation α
rolls the tip by ``α r / C`` along the floor, on a circle of radius ``L cos θ`` around the grip,
so the cane's yaw changes by

    ψ = α r / (C L cos θ)        and, for rates,   ω_c = α̇ r / (C L cos θ).

Body frame of the cane's IMU (see :class:`~.protocol.Telemetry`): x along the shaft toward the
tip, y left, z completing the right-handed frame. For a cane pitched down by θ, the world's up
direction in the body frame is (−sin θ, 0, cos θ); the accelerometer measures it (times g) at rest
and the gyro's yaw rate is its angular rate projected on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TipGeometry", "pitch_from_accel", "yaw_rate_from_gyro", "limit", "wrap_angle"]


@dataclass(frozen=True)
class TipGeometry:
    """``tip_radius`` r (m), ``gear_ratio`` C (motor turns per tip turn), ``cane_length`` L (m,
    grip pivot to tip contact), ``counts_per_rev`` encoder counts per motor-shaft turn."""

    tip_radius: float
    gear_ratio: float
    cane_length: float
    counts_per_rev: int

    @property
    def rad_per_count(self) -> float:
        """Motor-shaft angle of one encoder count (rad)."""
        return 2.0 * math.pi / self.counts_per_rev

    def _lever(self, pitch: float) -> float:
        cos_theta = math.cos(pitch)
        if cos_theta < 0.05:  # cane nearly vertical: the tip cannot steer the yaw
            raise ValueError(f"cane pitch {math.degrees(pitch):.1f}° is too steep to steer")
        return self.gear_ratio * self.cane_length * cos_theta

    def yaw_from_motor(self, alpha: float, pitch: float) -> float:
        """ψ (rad) for a motor-shaft rotation α (rad) at pitch θ (rad): ψ = α r / (C L cos θ)."""
        return alpha * self.tip_radius / self._lever(pitch)

    def motor_from_yaw(self, psi: float, pitch: float) -> float:
        """The inverse: α = ψ C L cos θ / r (rad, or rad/s for rates)."""
        return psi * self._lever(pitch) / self.tip_radius


def pitch_from_accel(accel: tuple[float, float, float]) -> float:
    """Cane pitch θ (rad, positive = tip below the grip) from the body-frame specific force.

    At rest the accelerometer reads g·(−sin θ, 0, cos θ), so θ = atan2(−a_x, a_z).
    """
    ax, _, az = accel
    return math.atan2(-ax, az)


def yaw_rate_from_gyro(gyro: tuple[float, float, float], pitch: float) -> float:
    """ω_g: the world-vertical component (rad/s, positive counter-clockwise seen from above) of the
    body-frame angular rate, i.e. ω · (−sin θ, 0, cos θ)."""
    return -gyro[0] * math.sin(pitch) + gyro[2] * math.cos(pitch)


def limit(value: float, bound: float) -> float:
    """``value`` clipped to [−bound, bound]."""
    return max(-bound, min(bound, value))


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped to (−π, π]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
