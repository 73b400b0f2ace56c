"""Sim sensor options: ``prerender`` (the scripted walk rendered at open gives the frames rendered on
demand) and ToF ``min_confidence``."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

sim = pytest.importorskip("navaid_plugins.sim", reason="the sim sensor")


def _frames(**kw):
    sensor = sim.SimSensor(sim.SimConfig(scene="corridor", mode="tof", frames=6, **kw))
    sensor.open()
    try:
        return list(iter(sensor.read, None))
    finally:
        sensor.close()


def test_prerendered_walk_is_the_rendered_walk():
    live, ahead = _frames(), _frames(prerender=True)
    assert len(live) == len(ahead) == 6
    for a, b in zip(live, ahead):
        assert a.index == b.index and a.timestamp == b.timestamp
        assert np.array_equal(a.depth, b.depth) and np.array_equal(a.amplitude, b.amplitude)
        assert np.array_equal(a.ground_truth_pose, b.ground_truth_pose)
        assert np.array_equal(a.truth["free_space_abs"], b.truth["free_space_abs"])
        assert type(b.truth) is dict  # the truth polygons were computed when the walk was rendered


def test_prerender_refuses_a_guided_walk():
    with pytest.raises(ValidationError, match="prerender needs a scripted walk"):
        sim.SimConfig(prerender=True, walker="follow-guidance")


def test_tof_min_confidence_drops_the_low_confidence_pixels():
    sensor = sim.SimSensor(sim.SimConfig(scene="corridor", mode="tof", frames=1, min_confidence=0.3))
    frame = sensor.read()
    sensor.close()
    low = frame.confidence < 0.3
    assert low.any() and (~low & (frame.depth > 0)).any()
    assert np.all(frame.depth[low] == 0) and np.all(frame.points[low] == 0)
