"""Small in-memory plugins used by the core tests and the framework benchmark."""

from __future__ import annotations

import threading
import time

import numpy as np
from pydantic import Field

from navaid import Estimator, Frame, Guidance, Intrinsics, Output, PluginConfig, Scene, Sensor, hookimpl

INTR = Intrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=4.0, cy=3.0)


class MemoryConfig(PluginConfig):
    frames: int = Field(10, ge=0, description="number of frames held in memory (count)")
    fail_at: int | None = Field(None, ge=0, description="raise SensorError at this frame index")
    period: float = Field(1 / 30, gt=0, description="timestamp spacing (s)")


class MemorySensor(Sensor):
    """Frames of an 8×6 depth image held in memory."""

    name = "memory"
    Config = MemoryConfig
    provides = ("depth", "ground_truth_pose")

    def open(self):
        depth = np.ones((6, 8), np.float32)
        self._frames = [
            Frame(index=i, timestamp=i * self.config.period, intrinsics=INTR, depth=depth, ground_truth_pose=np.eye(4))
            for i in range(self.config.frames)
        ]
        self._i = 0

    def expected_frames(self):
        return self.config.frames

    def read(self):
        from navaid import SensorError

        if self.config.fail_at is not None and self._i == self.config.fail_at:
            raise SensorError("memory sensor unplugged")
        if self._i >= len(self._frames):
            return None
        f = self._frames[self._i]
        self._i += 1
        return f


class NullConfig(PluginConfig):
    pass


class DelayConfig(PluginConfig):
    seconds: float = Field(0.0, ge=0, description="sleep per frame (s)")


class NullEstimator(Estimator):
    """Provides an identity-plus-x pose: x = frame index × 1 cm (after sleeping ``seconds``)."""

    name = "null-estimator"
    Config = DelayConfig
    needs = ("depth",)
    provides = ("pose",)

    def process(self, state):
        if self.config.seconds:
            time.sleep(self.config.seconds)
        T = np.eye(4)
        T[0, 3] = 0.01 * state.frame.index
        return {"pose": T}


class FailingScene(Scene):
    """Raises on odd frames."""

    name = "failing-scene"
    Config = NullConfig
    needs = ("pose",)
    provides = ("floor",)

    def process(self, state):
        if state.frame.index % 2:
            raise ValueError("odd frame")
        return None


class NeedsFloor(Scene):
    """Needs a floor that nothing provides (for validation tests)."""

    name = "needs-floor"
    Config = NullConfig
    needs = ("floor",)


class SleepingScene(Scene):
    """Sleeps ``seconds`` per frame and records (thread, frame index, pose x) of each call."""

    name = "sleeping-scene"
    Config = DelayConfig
    needs = ("pose",)
    calls: list[tuple[str, int, float]] = []

    def process(self, state):
        time.sleep(self.config.seconds)
        SleepingScene.calls.append((threading.current_thread().name, state.frame.index, float(state.pose[0, 3])))
        return {}


class SleepConfig(PluginConfig):
    seconds: float = Field(0.0, ge=0, description="sleep per frame (s)")
    flush_file: str | None = Field(None, description="file that receives the count when closed (path)")


class CountingOutput(Output):
    """Counts emitted states; optionally sleeps per frame."""

    name = "counting-output"
    Config = SleepConfig
    instances: list["CountingOutput"] = []

    def open(self):
        self.count = 0
        self.times = []
        self.flushed = False
        CountingOutput.instances.append(self)

    def emit(self, state):
        if self.config.seconds:
            time.sleep(self.config.seconds)
        self.count += 1
        self.times.append(time.perf_counter())

    def _close(self):
        self.flushed = True
        if self.config.flush_file:
            with open(self.config.flush_file, "w") as f:
                f.write(str(self.count))


class HeadingConfig(PluginConfig):
    heading_deg: float = Field(30.0, description="the heading given every frame (deg, absolute frame, + = left)")


class SteeringScene(Scene):
    """Provides a constant ``guidance`` heading (for sensors that follow guidance)."""

    name = "steering-scene"
    Config = HeadingConfig
    provides = ("guidance",)

    def process(self, state):
        return {"guidance": Guidance(heading=float(np.radians(self.config.heading_deg)), source="manhattan")}


class UndeclaredScene(Scene):
    """Returns a field it does not declare (a contract violation the core reports)."""

    name = "undeclared-scene"
    Config = NullConfig
    provides = ("floor",)

    def process(self, state):
        return {"guidance": 1}


@hookimpl
def navaid_register_plugins(register):
    for cls in (MemorySensor, NullEstimator, FailingScene, NeedsFloor, SleepingScene, SteeringScene, CountingOutput, UndeclaredScene):
        register(cls)
