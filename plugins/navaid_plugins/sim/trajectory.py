"""Walker motion: scripted walks along paths, the head on top of the body, and the IMU.

A :class:`PathWalk` walks a :class:`~navaid_plugins.sim.scene.Path2D` at constant speed with its
corners rounded by circular arcs (radius = speed / turn rate, shrunk where segments are short),
so the heading is continuous and the yaw rate is bounded; closed paths are walked ``laps`` times
and end exactly where and how they started. :class:`LookAround` stands still and turns the head.
A :class:`Head` puts the camera on the body: height, pitch down, and (scaled by ``head_motion``)
a walking bob (2 cm at the step frequency), a lateral sway (1.5 cm at half of it), and ±1° pitch and
roll oscillations. :func:`imu_samples` differentiates the camera pose: gyro = angular velocity in
the camera frame (rad/s), accel = specific force in the camera frame (m/s², +9.81 up at rest).

Body pose: (x, y) m and yaw rad (0 = +x, counter-clockwise) in the world = absolute frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from navaid import ImuSample

from .scene import Path2D

__all__ = ["BodyMotion", "PathWalk", "LookAround", "Head", "imu_samples", "GRAVITY", "CAMERA_IN_BODY"]

GRAVITY = 9.80665
#: Rotation taking camera (x right, y down, z forward) to body (x forward, y left, z up) axes.
CAMERA_IN_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
STEP_FREQUENCY_HZ = 1.8


class BodyMotion(Protocol):
    """Where the body is at time t (s): (x, y, yaw) and whether it is walking."""

    duration: float

    def body(self, t: float) -> tuple[float, float, float]: ...

    def walking(self, t: float) -> bool: ...


@dataclass
class _Line:
    p: np.ndarray
    d: np.ndarray
    length: float

    def at(self, s: float) -> tuple[np.ndarray, float]:
        return self.p + self.d * s, math.atan2(self.d[1], self.d[0])


@dataclass
class _Arc:
    center: np.ndarray
    radius: float
    a0: float
    sign: float
    length: float

    def at(self, s: float) -> tuple[np.ndarray, float]:
        a = self.a0 + self.sign * s / self.radius
        return self.center + self.radius * np.array([math.cos(a), math.sin(a)]), a + self.sign * math.pi / 2


class PathWalk:
    """Constant-speed walk along ``path`` with corners rounded to ``radius`` (m)."""

    def __init__(self, path: Path2D, speed: float, radius: float, laps: int = 1):
        if speed <= 0:
            raise ValueError("speed must be positive")
        pts = path.points
        self.closed = path.closed
        self.speed = speed
        if self.closed:
            n = len(pts)
            corners = list(range(n))
            verts = pts
        else:
            n = len(pts)
            corners = list(range(1, n - 1))
            verts = pts
        tangent = {}
        for k in corners:
            prev, nxt = verts[(k - 1) % n], verts[(k + 1) % n]
            d1, d2 = verts[k] - prev, nxt - verts[k]
            l1, l2 = np.linalg.norm(d1), np.linalg.norm(d2)
            d1, d2 = d1 / l1, d2 / l2
            turn = math.atan2(d1[0] * d2[1] - d1[1] * d2[0], float(d1 @ d2))
            if abs(turn) < 1e-9:
                continue
            r = min(radius, 0.49 * min(l1, l2) / math.tan(abs(turn) / 2))
            tangent[k] = (r, turn, d1, d2, r * math.tan(abs(turn) / 2))
        pieces: list = []
        m = n if self.closed else n - 1
        for k in range(m):
            a, b = verts[k], verts[(k + 1) % n]
            d = (b - a) / np.linalg.norm(b - a)
            start = a + d * tangent[k][4] if k in tangent else a
            end = b - d * tangent[(k + 1) % n][4] if (k + 1) % n in tangent else b
            if k == 0 and self.closed and 0 in tangent:
                raise ValueError("a closed path must start on a straight edge (its first point between collinear neighbours)")
            length = float(np.linalg.norm(end - start))
            if length > 1e-9:
                pieces.append(_Line(start, d, length))
            j = (k + 1) % n
            if j in tangent and (self.closed or j < n - 1):
                r, turn, d1, d2, tau = tangent[j]
                sign = 1.0 if turn > 0 else -1.0
                normal = np.array([-d1[1], d1[0]]) * sign
                center = end + normal * r
                a0 = math.atan2(end[1] - center[1], end[0] - center[0])
                pieces.append(_Arc(center, r, a0, sign, r * abs(turn)))
        self.pieces = pieces
        self.cum = np.concatenate([[0.0], np.cumsum([p.length for p in pieces])])
        self.length = float(self.cum[-1])
        self.laps = laps if self.closed else 1
        self.duration = self.length * self.laps / speed
        self._yaw_unwrap = self._unwrap_offsets()

    def _unwrap_offsets(self) -> list[float]:
        """Multiples of 2π added per piece so the yaw is continuous along one lap."""
        offs, prev = [], None
        acc = 0.0
        for p in self.pieces:
            _, yaw0 = p.at(0.0)
            if prev is not None:
                while yaw0 + acc - prev > math.pi:
                    acc -= 2 * math.pi
                while yaw0 + acc - prev < -math.pi:
                    acc += 2 * math.pi
            offs.append(acc)
            _, yaw1 = p.at(p.length)
            prev = yaw1 + acc
        self._lap_turn = (prev - (self.pieces[0].at(0.0)[1])) if self.pieces else 0.0
        return offs

    def body(self, t: float) -> tuple[float, float, float]:
        """Body pose at t (s). Before t = 0 the walk extends backwards along its first
        direction (so derivatives at t = 0 are those of the walk); after the end an open path
        stands still and a loop goes on."""
        s_total = t * self.speed
        if not self.closed:
            s_total = min(s_total, self.length)
        lap = math.floor(s_total / self.length) if self.length > 0 else 0
        if t < 0:
            lap = 0
        s = s_total - lap * self.length
        k = int(np.searchsorted(self.cum, s, side="right") - 1)
        k = min(max(k, 0), len(self.pieces) - 1)
        p, yaw = self.pieces[k].at(s - self.cum[k])
        yaw += self._yaw_unwrap[k] + lap * self._lap_turn
        return float(p[0]), float(p[1]), yaw

    def walking(self, t: float) -> bool:
        return t < self.duration or self.closed


class LookAround:
    """Stand at (x, y) and turn the head: yaw = yaw0 ± 0.6 rad over 6 s cycles for ``duration``."""

    def __init__(self, x: float, y: float, yaw0: float, duration: float = 12.0, amplitude: float = 0.6):
        self.x, self.y, self.yaw0 = x, y, yaw0
        self.duration = duration
        self.amplitude = amplitude

    def body(self, t: float) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw0 + self.amplitude * math.sin(2 * math.pi * t / 6.0)

    def walking(self, t: float) -> bool:
        return False


@dataclass
class Head:
    """The camera on the body: ``height`` m above the floor, ``pitch`` rad down, ``motion`` scale
    of the walking head motion (0 = a rigid mount), ``step_hz`` step frequency."""

    height: float = 1.65
    pitch: float = math.radians(15)
    motion: float = 1.0
    step_hz: float = STEP_FREQUENCY_HZ

    def pose(self, x: float, y: float, yaw: float, t: float, walking: bool) -> np.ndarray:
        """T_world_camera (4×4) for the body at (x, y, yaw) at time t."""
        k = self.motion if walking else 0.0
        w = 2 * math.pi * self.step_hz * t
        bob = 0.02 * k * math.sin(w)
        sway = 0.015 * k * math.sin(w / 2)
        pitch = self.pitch + math.radians(1.0) * k * math.sin(w + 0.7)
        roll = math.radians(1.0) * k * math.sin(w / 2 + 0.3)
        cy, sy = math.cos(yaw), math.sin(yaw)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cr, sr = math.cos(roll), math.sin(roll)
        # body rotation Rz(yaw)·Ry(pitch)·Rx(roll) (x forward, y left, z up), then the camera axes:
        # camera x = −body y, camera y = −body z, camera z = body x (CAMERA_IN_BODY)
        b0 = (cy * cp, sy * cp, -sp)
        b1 = (cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr)
        b2 = (cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr)
        T = np.eye(4)
        T[:3, 0] = (-b1[0], -b1[1], -b1[2])
        T[:3, 1] = (-b2[0], -b2[1], -b2[2])
        T[:3, 2] = b0
        T[:3, 3] = (x - sy * sway, y + cy * sway, self.height + bob)
        return T

    def periodic(self, duration: float) -> Head:
        """This head with its step frequency adjusted so that the head motion (sway at half the
        step frequency) completes whole cycles in ``duration`` s (closed loops end as they began)."""
        cycles = max(1, round(self.step_hz * duration / 2))
        return Head(self.height, self.pitch, self.motion, 2 * cycles / duration)


def _log_so3(r: np.ndarray) -> np.ndarray:
    c = (np.trace(r) - 1) / 2
    angle = math.acos(min(1.0, max(-1.0, c)))
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-8:
        return w / 2
    return w * angle / (2 * math.sin(angle))


def imu_samples(pose_at, t0: float, t1: float, rate: float, rng: np.random.Generator | None = None,
                gyro_sigma: float = 0.0, accel_sigma: float = 0.0) -> list[ImuSample]:
    """IMU samples at multiples of 1/``rate`` in (t0, t1] from ``pose_at(t)`` → T_world_camera.

    gyro = vee(log(R(t−h)ᵀ R(t+h))) / 2h (rad/s, camera frame), accel = R(t)ᵀ (p̈(t) + g·z)
    (m/s², camera frame) by central differences with h = 1 ms; white noise of the given sigmas
    when ``rng`` is given.
    """
    out = []
    k0 = math.floor(t0 * rate + 1e-9) + 1
    k1 = math.floor(t1 * rate + 1e-9)
    h = 1e-3
    up = np.array([0.0, 0.0, GRAVITY])
    for k in range(k0, k1 + 1):
        t = k / rate
        ta, tm, tb = pose_at(t - h), pose_at(t), pose_at(t + h)
        gyro = _log_so3(ta[:3, :3].T @ tb[:3, :3]) / (2 * h)
        acc_w = (ta[:3, 3] - 2 * tm[:3, 3] + tb[:3, 3]) / (h * h) + up
        accel = tm[:3, :3].T @ acc_w
        if rng is not None:
            gyro = gyro + gyro_sigma * rng.standard_normal(3)
            accel = accel + accel_sigma * rng.standard_normal(3)
        out.append(ImuSample(t, tuple(float(v) for v in gyro), tuple(float(v) for v in accel)))
    return out
