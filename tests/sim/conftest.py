"""Shared fixtures of the sim sensor tests: frames rendered once per session."""

from __future__ import annotations

import pytest

from navaid_plugins.sim import SimConfig, SimSensor
from navaid_plugins.sim.builtin import BUILTIN_SCENES

SCENES = tuple(BUILTIN_SCENES)


def frames_of(n: int = 1, **config) -> tuple[SimSensor, list]:
    """The first ``n`` frames of a sim sensor built from ``config``."""
    sensor = SimSensor(SimConfig(**config))
    sensor.open()
    out = []
    for _ in range(n):
        frame = sensor.read()
        if frame is None:
            break
        out.append(frame)
    return sensor, out


@pytest.fixture(scope="session")
def straight_frames():
    """{scene: (sensor, [frame 0, frame 45])} of each built-in scene walking straight (rgbd)."""
    out = {}
    for name in SCENES:
        sensor = SimSensor(SimConfig(scene=name, trajectory="straight", seed=3))
        out[name] = (sensor, [sensor.frame_at(0), sensor.frame_at(45)])
    return out
