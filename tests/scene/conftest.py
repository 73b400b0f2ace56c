"""Shared fixtures of the scene tests: the real frames of ../shared/data (read through the
``recording`` sensor) and a runner for manhattan-floor + free-space."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from navaid import State

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def data_path(name: str) -> Path:
    """A data set of ../shared/data, or a skip when it is absent."""
    path = DATA / name
    if not path.exists():
        pytest.skip(f"{path} is absent (real frames are read from ../shared/data beside the checkout)")
    return path


def read_first_frame(**config):
    """The first frame of a recording, read by the ``recording`` sensor."""
    from navaid_plugins.recording import RecordingSensor

    sensor = RecordingSensor(RecordingSensor.Config(**config))
    try:
        return sensor.read()
    finally:
        sensor.close()


def run_scene_plugins(frame, plugins) -> State:
    state = State(frame)
    for plugin in plugins:
        for name, value in (plugin.process(state) or {}).items():
            state.set(name, value)
    return state


def floor_xy_abs(points_cam: np.ndarray, state: State) -> np.ndarray:
    """Absolute (x, y) of camera-frame points projected vertically onto the floor."""
    T = state.world_from_camera
    return (points_cam @ T[:3, :3].T + T[:3, 3])[:, :2]
