"""The host controller's logic on synthetic telemetry: heading, steering law, safety rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navaid import Frame, Intrinsics, State
from navaid_plugins.rolling_tip.controller import CaneController, ControlSettings, HeadingEstimator
from navaid_plugins.rolling_tip.emulator import DEFAULT_GEOMETRY
from navaid_plugins.rolling_tip.intent import IntentDetector
from navaid_plugins.rolling_tip.output import heading_from_state
from navaid_plugins.rolling_tip.protocol import Clutch, Fault, Mode, MotorTarget, Telemetry

THETA = math.radians(40)


def controller() -> CaneController:
    settings = ControlSettings(
        geometry=DEFAULT_GEOMETRY,
        max_yaw_rate=math.radians(30),
        heading_gain=2.0,
        telemetry_timeout=0.1,
        guidance_timeout=0.5,
        pitch_time_constant=0.2,
        resend_interval=0.1,
    )
    intent = IntentDetector(math.radians(2), 0.02, 0.1, math.radians(10), 1.0)
    return CaneController(settings, intent)


def telemetry(t: float, encoder: int = 0, yaw_rate: float = 0.0, clutch: int = 0, mode: int = 0, faults: int = 0) -> Telemetry:
    up = (-math.sin(THETA), 0.0, math.cos(THETA))
    g = [round(yaw_rate * u * 1e3) for u in up]
    a = [round(9.80665 * u * 1e3) for u in up]
    return Telemetry(int(t * 1e6), encoder, g[0], g[1], g[2], a[0], a[1], a[2], clutch, mode, faults, 0)


def test_heading_from_world_from_camera_and_pose():
    frame = Frame(index=0, timestamp=0.0, intrinsics=Intrinsics(8, 6, 5.0, 5.0, 4.0, 3.0))
    state = State(frame)
    yaw = math.radians(25)
    # camera looking along absolute (cos, sin, 0): z axis of T_abs_camera
    R = np.array([[math.sin(yaw), 0, math.cos(yaw)], [-math.cos(yaw), 0, math.sin(yaw)], [0, -1, 0]])
    T = np.eye(4)
    T[:3, :3] = R
    state.world_from_camera = T
    assert heading_from_state(state) == pytest.approx(yaw)
    state.world_from_camera = None
    P = np.eye(4)
    P[:3, :3] = [[math.cos(yaw), 0, -math.sin(yaw)], [0, 1, 0], [math.sin(yaw), 0, math.cos(yaw)]]  # turned left
    state.pose = P
    assert heading_from_state(state) == pytest.approx(yaw)
    state.pose = None
    assert heading_from_state(state) is None


def test_heading_estimator_adds_the_gyro_since_the_reference():
    est = HeadingEstimator()
    for k in range(100):  # 1 s at 0.2 rad/s
        est.add_rate(k * 0.01, 0.2, 0.01)
    est.set_reference(1.0, 0.5)  # the camera said 1.0 rad for the frame received at t = 0.5 s
    assert est.heading == pytest.approx(1.0 + 0.2 * 0.49, abs=0.005)


def test_active_steering_is_rate_limited_and_faults_force_passive():
    c = controller()
    c.set_guidance(math.radians(90), 0.0)
    assert c.on_telemetry(telemetry(0.0), 0.0)[:3] == [Mode(1, 1), MotorTarget(1, 0), Clutch(1)]
    commands = c.on_telemetry(telemetry(0.01, clutch=1, mode=1), 0.01)
    (motor,) = [m for m in commands if isinstance(m, MotorTarget)]
    expected = DEFAULT_GEOMETRY.motor_from_yaw(math.radians(30), THETA) * 1e3  # 90° error → clipped
    assert motor.value == pytest.approx(expected, rel=0.02)
    assert c.status().mode == "active"
    # a motor fault flag
    c.on_telemetry(telemetry(0.02, clutch=1, mode=1, faults=int(Fault.MOTOR)), 0.02)
    assert c.status().mode == "passive" and c.status().reason == "firmware-fault"
    c.on_telemetry(telemetry(0.03), 0.03)
    assert c.status().mode == "active"
    # telemetry stops: passive after the timeout
    assert c.tick(0.09) == [] and c.tick(0.14)[0] == Mode(0, 7) and c.status().reason == "link-fault"
    # stale guidance
    c.on_telemetry(telemetry(0.6), 0.6)
    assert c.status().reason == "stale-guidance"
    # the watchdog flag alone is no reason to stay passive; it is counted once per trip
    c.set_guidance(0.0, 0.7)
    c.on_telemetry(telemetry(0.7, faults=int(Fault.WATCHDOG)), 0.7)
    c.on_telemetry(telemetry(0.71, faults=int(Fault.WATCHDOG)), 0.71)
    assert c.status().mode == "active" and c.firmware_watchdog_trips == 1


def test_commands_are_resent_when_the_firmware_disagrees():
    c = controller()
    c.set_guidance(0.0, 0.0)
    c.on_telemetry(telemetry(0.0), 0.0)
    assert c.active
    assert not any(isinstance(m, Clutch) for m in c.on_telemetry(telemetry(0.05), 0.05))  # within 100 ms
    assert Clutch(1) in c.on_telemetry(telemetry(0.11), 0.11)


def test_a_frozen_host_is_not_a_dead_link_but_a_dead_link_is_still_found():
    c = controller()
    c.set_guidance(0.0, 0.0)
    for k in range(5):
        c.on_telemetry(telemetry(k * 0.01, clutch=1, mode=1), k * 0.01)
    assert c.active
    # the process froze for 0.4 s; telemetry waited in the buffer: no link fault on waking
    assert c.tick(0.44) == [] and c.active and c.stalls == 1
    c.on_telemetry(telemetry(0.45, clutch=1, mode=1), 0.45)
    # the link dies and the host keeps freezing for 0.15 s at a time: found within a few ticks
    t, ticks = 0.45, 0
    while c.active:
        t += 0.15
        c.set_guidance(0.0, t)
        c.tick(t)
        ticks += 1
    assert c.status().reason == "link-fault" and ticks <= 4
