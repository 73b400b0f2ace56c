"""Walks: loops close, seeds reproduce and differ, the IMU agrees with the ground-truth motion,
and the follow-guidance walker turns toward the guidance heading and stops on arrival."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navaid import Guidance, State
from navaid_plugins.sim import SimConfig, SimSensor, make_scene
from navaid_plugins.sim.trajectory import GRAVITY

from .conftest import SCENES, frames_of


def yaw_of(T: np.ndarray) -> float:
    f = T[:3, 2]
    return math.atan2(f[1], f[0])


@pytest.mark.parametrize("name", SCENES)
def test_loops_close(name):
    sensor = SimSensor(SimConfig(scene=name, trajectory="loop", seed=2))
    n = sensor.expected_frames()
    first, last = sensor.pose_at(0.0), sensor.pose_at((n - 1) * sensor.dt)
    assert np.allclose(first, last, atol=1e-9), "the last frame of a loop is its first pose"
    # and the walk really went somewhere: a loop of several metres around the scene
    xy = np.array([sensor.pose_at(t)[:2, 3] for t in np.linspace(0, (n - 1) * sensor.dt, 50)])
    assert np.ptp(xy[:, 0]) > 2.0 and np.ptp(xy[:, 1]) > 1.0
    assert n == pytest.approx(sensor.motion.length * sensor.config.fps / sensor.config.speed, rel=0.02)


def test_corridor_loops_are_20_to_40_m():
    lengths = [SimSensor(SimConfig(scene="corridor", trajectory="loop", seed=s)).motion.length for s in range(10)]
    assert min(lengths) >= 20.0 and max(lengths) <= 40.0


def test_two_laps_end_at_the_start():
    sensor = SimSensor(SimConfig(scene="office", trajectory="loop", laps=2, seed=1))
    n = sensor.expected_frames()
    assert np.allclose(sensor.pose_at(0.0), sensor.pose_at((n - 1) * sensor.dt), atol=1e-9)


def test_seeds_reproduce_exactly_and_differ():
    _, a = frames_of(3, scene="office", trajectory="turn", seed=5)
    _, b = frames_of(3, scene="office", trajectory="turn", seed=5)
    _, c = frames_of(3, scene="office", trajectory="turn", seed=6)
    for fa, fb in zip(a, b):
        assert np.array_equal(fa.color, fb.color) and np.array_equal(fa.depth, fb.depth)
        assert np.array_equal(fa.ground_truth_pose, fb.ground_truth_pose)
        assert [s.accel for s in fa.imu] == [s.accel for s in fb.imu]
    assert not np.array_equal(a[0].color, c[0].color)
    # the seed varies the scene itself: its size and its furniture
    s5, s6 = make_scene("office", 5), make_scene("office", 6)
    assert s5.fingerprint() != s6.fingerprint()
    assert len(s5.items) != len(s6.items) or not np.allclose(s5.start, s6.start)
    # noise differs from frame to frame
    assert not np.array_equal(a[1].depth, a[2].depth)


def test_imu_matches_the_ground_truth_motion():
    sensor, frames = frames_of(40, scene="corridor", trajectory="turn", seed=0, noise=False, head_motion=0.5)
    for prev, cur in zip(frames, frames[1:]):
        assert 6 <= len(cur.imu) <= 7
        assert all(prev.timestamp < s.timestamp <= cur.timestamp + 1e-9 for s in cur.imu)
        # integrate the gyro over the interval (rotation in the camera frame) and compare
        R = np.eye(3)
        samples = [s for s in cur.imu]
        dt = 1.0 / sensor.config.imu_rate
        for s in samples:
            w = np.asarray(s.gyro) * dt
            angle = np.linalg.norm(w)
            K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / max(angle, 1e-12)
            R = R @ (np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K)
        # the samples cover the interval up to the frame time, so compare rotation angles
        rel = prev.ground_truth_pose[:3, :3].T @ cur.ground_truth_pose[:3, :3]
        a_true = math.acos(min(1.0, (np.trace(rel) - 1) / 2))
        a_imu = math.acos(min(1.0, (np.trace(R) - 1) / 2))
        assert a_imu == pytest.approx(a_true, abs=2e-3)
    # at walking speed on a straight line with a rigid head the accelerometer reads gravity only
    sensor, frames = frames_of(5, scene="corridor", trajectory="straight", noise=False, head_motion=0.0)
    for f in frames:
        for s in f.imu:
            R = sensor.pose_at(s.timestamp)[:3, :3]
            assert np.allclose(s.accel, R.T @ [0, 0, GRAVITY], atol=1e-3)
            assert np.allclose(s.gyro, 0.0, atol=1e-6)


def test_turn_rate_on_the_turn():
    sensor = SimSensor(SimConfig(scene="office", trajectory="turn", speed=1.0, turn_rate_deg=90, head_motion=0))
    ts = np.arange(0, sensor.motion.duration, 0.05)
    yaws = np.unwrap([yaw_of(sensor.pose_at(t)) for t in ts])
    rate = np.abs(np.diff(yaws)) / 0.05
    assert rate.max() <= math.radians(90) * 1.01
    assert abs(yaws[-1] - yaws[0]) == pytest.approx(math.pi / 2, abs=1e-6)


def _state(frame, heading: float | None, arrived: bool = False) -> State:
    s = State(frame)
    if heading is not None:
        s.guidance = Guidance(heading=heading, source="test", arrived=arrived)
    return s


def test_follow_guidance_walker_turns_toward_the_heading_and_stops():
    sensor = SimSensor(SimConfig(scene="office", walker="follow-guidance", speed=0.8, turn_rate_deg=60, head_motion=0, noise=False))
    assert sensor.uses == ("guidance",)
    sensor.open()
    target = math.radians(80)
    frames = [sensor.read()]
    sensor.feedback(_state(frames[-1], None))  # no guidance yet: keeps its heading
    frames.append(sensor.read())
    assert yaw_of(frames[1].ground_truth_pose) == pytest.approx(yaw_of(frames[0].ground_truth_pose), abs=1e-9)
    for _ in range(60):
        sensor.feedback(_state(frames[-1], target))
        frames.append(sensor.read())
    yaws = np.unwrap([yaw_of(f.ground_truth_pose) for f in frames])
    steps = np.diff(yaws)
    assert (steps >= -1e-9).all(), "it turns left, toward the heading"
    assert steps.max() <= math.radians(60) / 30 + 1e-9, "at most the turn rate"
    assert yaws[-1] == pytest.approx(target, abs=1e-6), "and then holds the heading"
    step = np.linalg.norm(frames[-1].ground_truth_pose[:2, 3] - frames[-2].ground_truth_pose[:2, 3])
    assert step == pytest.approx(0.8 / 30, rel=1e-6)
    # the IMU sees the turn: mid-turn the gyro turns about the world's up axis at the turn rate
    mid = frames[10].imu[3]
    up_in_camera = frames[10].ground_truth_pose[:3, :3].T @ [0, 0, 1]
    assert np.asarray(mid.gyro) @ up_in_camera == pytest.approx(math.radians(60), rel=1e-3)
    # arrival ends the walk
    sensor.feedback(_state(frames[-1], target, arrived=True))
    assert sensor.read() is None
    assert sensor.stats()["arrived"] is True
    assert sensor.stats()["walked_m"] == pytest.approx(0.8 * (len(frames) - 1) / 30, rel=1e-6)
