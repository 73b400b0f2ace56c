"""The physical cane simulated by the emulator: motor, gearhead, clutch, rolling tip, IMU and a
user who follows the tip or swings the cane.

Cane yaw rate Ω (rad/s, world vertical):

* clutch engaged, user following: the tip rolls without slip, Ω = ω_tip = α̇ r / (C L cos θ);
* clutch engaged, user swinging: the user overpowers the tip, Ω = Ω_swing and the tip slides
  (true slip S = ω_tip − Ω);
* clutch free: the tip rolls freely, Ω = Ω_swing when swinging, 0 when walking straight.

The swing is Ω_swing(τ) = A 2πf sin(2πf τ) (a ±A sweep at f Hz, τ since the swing began). The
pitch θ oscillates with the gait; the IMU adds white noise and a small gyro bias. The motor
follows its rate set-point with a first-order lag and a rate limit.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from .kinematics import TipGeometry

__all__ = ["CaneModel", "UserModel", "GRAVITY"]

GRAVITY = 9.80665


@dataclass
class UserModel:
    """``behaviour``: follow, swing or follow-then-swing. In follow-then-swing the user's timeline
    starts when the host first engages the clutch (the user sets off with the active cane): they
    follow for ``follow_s``, swing for ``swing_s`` (inf = until the end), then follow again.
    Swing amplitude ``swing_amplitude`` (rad) at ``swing_frequency`` (Hz)."""

    behaviour: str = "follow"
    follow_s: float = 3.0
    swing_s: float = math.inf
    swing_amplitude: float = math.radians(20.0)
    swing_frequency: float = 1.0

    def phase(self, t: float, t_engaged: float | None) -> tuple[str, float]:
        """("follow" | "swing", seconds since this swing began) at emulator time ``t`` (s);
        ``t_engaged`` the time of the first clutch engagement (None before it)."""
        if self.behaviour == "follow":
            return "follow", 0.0
        if self.behaviour == "swing":
            return "swing", t
        if t_engaged is None:
            return "follow", 0.0
        since = t - t_engaged
        if self.follow_s <= since < self.follow_s + self.swing_s:
            return "swing", since - self.follow_s
        return "follow", 0.0

    def swing_rate(self, tau: float) -> float:
        w = 2.0 * math.pi * self.swing_frequency
        return self.swing_amplitude * w * math.sin(w * tau)


@dataclass
class CaneModel:
    """State of the simulated cane. Angles in rad, rates in rad/s, time in s."""

    geometry: TipGeometry
    user: UserModel
    pitch_mean: float = math.radians(40.0)
    pitch_sway: float = math.radians(2.0)
    gait_frequency: float = 1.8
    motor_time_constant: float = 0.02
    motor_max_rate: float = 800.0
    gyro_noise: float = 0.003
    gyro_bias: float = 0.001
    accel_noise: float = 0.05
    seed: int = 0
    alpha: float = 0.0
    alpha_rate: float = 0.0
    yaw: float = 0.0
    yaw_rate: float = 0.0
    pitch: float = 0.0
    pitch_rate: float = 0.0
    slip: float = 0.0
    phase: str = "follow"
    rng: random.Random = field(init=False)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)
        self.pitch = self.pitch_mean

    def step(
        self, t: float, dt: float, motor_rate_target: float, clutch_engaged: bool, t_engaged: float | None
    ) -> None:
        """Advance by ``dt`` to time ``t`` with the motor-shaft rate set-point (rad/s);
        ``t_engaged`` as in :meth:`UserModel.phase`."""
        target = max(-self.motor_max_rate, min(self.motor_max_rate, motor_rate_target))
        self.alpha_rate += (target - self.alpha_rate) * min(1.0, dt / self.motor_time_constant)
        self.alpha += self.alpha_rate * dt
        gait = 2.0 * math.pi * self.gait_frequency
        self.pitch = self.pitch_mean + self.pitch_sway * math.sin(gait * t)
        self.pitch_rate = self.pitch_sway * gait * math.cos(gait * t)
        self.phase, tau = self.user.phase(t, t_engaged)
        tip_rate = self.geometry.yaw_from_motor(self.alpha_rate, self.pitch)
        user_rate = self.user.swing_rate(tau) if self.phase == "swing" else 0.0
        if clutch_engaged:
            self.yaw_rate = tip_rate if self.phase == "follow" else user_rate
            self.slip = tip_rate - self.yaw_rate
        else:
            self.yaw_rate, self.slip = user_rate, 0.0
        self.yaw += self.yaw_rate * dt

    @property
    def encoder(self) -> int:
        """Motor-shaft encoder count."""
        return math.floor(self.alpha / self.geometry.rad_per_count)

    def gyro(self) -> tuple[float, float, float]:
        """Body-frame angular rate (rad/s): yaw rate on the up axis (−sin θ, 0, cos θ), the gait's
        pitch rate on y, plus noise and bias."""
        n = self.rng.gauss
        s, c = math.sin(self.pitch), math.cos(self.pitch)
        return (
            -s * self.yaw_rate + self.gyro_bias + n(0.0, self.gyro_noise),
            self.pitch_rate + n(0.0, self.gyro_noise),
            c * self.yaw_rate + self.gyro_bias + n(0.0, self.gyro_noise),
        )

    def accel(self, t: float) -> tuple[float, float, float]:
        """Body-frame specific force (m/s²): gravity reaction plus the gait's forward surge."""
        n = self.rng.gauss
        s, c = math.sin(self.pitch), math.cos(self.pitch)
        surge = 0.3 * math.sin(2.0 * math.pi * self.gait_frequency * t)
        return (
            -s * GRAVITY + c * surge + n(0.0, self.accel_noise),
            n(0.0, self.accel_noise),
            c * GRAVITY + s * surge + n(0.0, self.accel_noise),
        )
