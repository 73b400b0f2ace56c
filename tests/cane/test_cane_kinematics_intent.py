"""The paper's kinematics ψ = α r / (C L cos θ), IMU attitude, and the slip-based intent detector."""

from __future__ import annotations

import math

import pytest

from navaid_plugins.rolling_tip.intent import IntentDetector
from navaid_plugins.rolling_tip.kinematics import (
    TipGeometry,
    pitch_from_accel,
    wrap_angle,
    yaw_rate_from_gyro,
)
from navaid_plugins.rolling_tip.protocol import Key, ModeReason

GEOMETRY = TipGeometry(tip_radius=0.025, gear_ratio=19.0, cane_length=1.2, counts_per_rev=2048)


def test_yaw_from_motor_matches_rolling_geometry():
    """One tip revolution rolls 2πr on a circle of radius L cos θ around the grip."""
    theta = math.radians(40)
    alpha = 2 * math.pi * GEOMETRY.gear_ratio  # motor turns for one tip turn
    arc = 2 * math.pi * GEOMETRY.tip_radius
    assert GEOMETRY.yaw_from_motor(alpha, theta) == pytest.approx(arc / (GEOMETRY.cane_length * math.cos(theta)))
    psi = math.radians(30)
    assert GEOMETRY.yaw_from_motor(GEOMETRY.motor_from_yaw(psi, theta), theta) == pytest.approx(psi)
    # 30°/s at θ = 40° needs ≈ 0.52·19·1.2·0.766/0.025 ≈ 366 rad/s at the motor shaft
    assert GEOMETRY.motor_from_yaw(math.radians(30), theta) == pytest.approx(365.8, rel=1e-3)


def test_steep_cane_cannot_steer():
    with pytest.raises(ValueError):
        GEOMETRY.motor_from_yaw(0.1, math.radians(89))


def test_pitch_and_yaw_rate_from_imu():
    theta = math.radians(35)
    up = (-math.sin(theta), 0.0, math.cos(theta))
    assert pitch_from_accel(tuple(9.81 * u for u in up)) == pytest.approx(theta)
    omega = 0.4  # rad/s about the world vertical
    gyro = tuple(omega * u for u in up)
    assert yaw_rate_from_gyro(gyro, theta) == pytest.approx(omega)
    # a pure pitch rate (body y) is not yaw
    assert yaw_rate_from_gyro((0.0, 1.0, 0.0), theta) == 0.0


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def detector() -> IntentDetector:
    return IntentDetector(
        slip_threshold=math.radians(2.0),
        slip_confirm_s=0.02,
        settle_s=0.1,
        compliance_rate=math.radians(10.0),
        debounce_s=1.0,
    )


def feed(det: IntentDetector, t0: float, t1: float, omega_c: float, omega_g: float, clutch: bool = True) -> float:
    t = t0
    while t < t1:
        det.update(t, omega_c, omega_g, clutch)
        t += 0.01
    return t


def test_slip_above_threshold_switches_to_passive_and_compliance_brings_it_back():
    det = detector()
    t = feed(det, 0.0, 1.0, math.radians(20), math.radians(19.2))  # |S| = 0.8°/s: compliant
    assert det.decision().active
    t = feed(det, t, t + 0.015, math.radians(20), math.radians(-40))  # swing starts
    assert det.decision().active  # not yet confirmed (20 ms)
    t = feed(det, t, t + 0.02, math.radians(20), math.radians(-60))
    assert not det.decision().active and det.decision().reason == ModeReason.SLIP
    # passive: clutch free; the user keeps swinging (|ω_g| > 10°/s), then walks straight
    t = feed(det, t, t + 2.0, 0.0, math.radians(80), clutch=False)
    assert not det.decision().active
    t = feed(det, t, t + 0.9, 0.0, math.radians(2), clutch=False)
    assert not det.decision().active  # debounce not over
    t = feed(det, t, t + 0.2, 0.0, math.radians(2), clutch=False)
    assert det.decision().active and det.decision().reason == ModeReason.COMPLIANT


def test_slip_is_not_judged_while_the_clutch_settles():
    det = detector()
    feed(det, 0.0, 0.09, math.radians(20), math.radians(-50))
    assert det.decision().active and det.slip is None


def test_single_noise_spike_does_not_switch():
    det = detector()
    t = feed(det, 0.0, 0.5, 0.0, 0.0)
    det.update(t, 0.0, math.radians(5), True)
    t = feed(det, t + 0.01, t + 0.5, 0.0, 0.0)
    assert det.decision().active


def test_keypad_forces_a_mode_until_auto():
    det = detector()
    feed(det, 0.0, 0.5, 0.0, 0.0)
    det.keypad(Key.PASSIVE)
    assert det.decision() == det.decision().__class__(False, ModeReason.KEYPAD, forced=True)
    det.keypad(Key.AUTO)
    assert det.decision().active and not det.decision().forced
