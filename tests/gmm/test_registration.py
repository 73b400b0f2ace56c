"""The last-N-frames option (``frames: N``): frames of a moving sim camera registered with their
poses into one virtual organised view, and the plugin recognising on it."""

from __future__ import annotations

import numpy as np
import pytest

from navaid import State
from navaid_plugins.gmm_recognizer.plugin import GmmRecognizer
from navaid_plugins.gmm_recognizer.registration import FrameWindow


@pytest.fixture(scope="module")
def walk():
    """Six consecutive frames of the sim's ToF camera walking the corridor (crc-sim's view)."""
    from navaid_plugins.sim.sensor import SimConfig, SimSensor

    sensor = SimSensor(SimConfig(scene="corridor", mode="tof", camera_height=0.8, pitch_deg=25))
    return [sensor.read() for _ in range(6)]


def test_registered_view_agrees_with_the_current_frame_and_extends_it(walk):
    window = FrameWindow(4, margin_px=24)
    for f in walk[:-1]:
        window.register(f, f.ground_truth_pose)
    cur = walk[-1]
    view = window.register(cur, cur.ground_truth_pose)
    h, w = cur.depth.shape
    assert view.points.shape == (h + 48, w + 48, 3)
    inner = view.points[24:-24, 24:-24, 2]
    ok = (inner > 0) & (cur.points[..., 2] > 0)
    assert ok.mean() > 0.9
    # the same surfaces: the registered points lie where the current frame measures them
    assert np.median(np.abs(inner[ok] - cur.points[..., 2][ok])) < 0.02
    # the earlier frames fill part of the margin beyond the current field of view
    margin = np.ones(view.depth.shape, bool)
    margin[24:-24, 24:-24] = False
    assert (view.depth[margin] > 0).mean() > 0.1


def test_unknown_pose_restarts_the_window(walk):
    window = FrameWindow(3, margin_px=0)
    window.register(walk[0], walk[0].ground_truth_pose)
    view = window.register(walk[1], None)
    assert len(window.frames) == 1
    assert np.array_equal(view.points, walk[1].points)


def test_plugin_recognises_on_registered_frames(walk):
    plugin = GmmRecognizer(GmmRecognizer.Config(frames=3))
    plugin.open()
    labels = []
    for f in walk[:3]:
        state = State(f)
        state.world_from_camera = f.ground_truth_pose
        labels.append({o.label for o in plugin.process(state)["objects"]})
    assert all({"ground", "wall"} & found for found in labels)
    assert "ground" in labels[-1]
