"""In-test plugins for the cane tests: a paced frame source and a fixed-heading guidance scene."""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from navaid import Frame, Guidance, Intrinsics, Output, PluginConfig, Scene, Sensor, hookimpl

INTR = Intrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=4.0, cy=3.0)


class PacedConfig(PluginConfig):
    frames: int = Field(90, ge=1, description="number of frames (count)")
    period: float = Field(1 / 30, gt=0, description="timestamp spacing (s); realtime runs are paced by it")


class PacedFrames(Sensor):
    """Tiny depth frames with timestamps ``index × period`` (the realtime scheduler paces them)."""

    name = "paced-frames"
    Config = PacedConfig
    provides = ("depth",)

    def open(self):
        self._i = 0
        self._depth = np.ones((6, 8), np.float32)

    def read(self):
        if self._i >= self.config.frames:
            return None
        frame = Frame(index=self._i, timestamp=self._i * self.config.period, intrinsics=INTR, depth=self._depth)
        self._i += 1
        return frame

    def expected_frames(self):
        return self.config.frames


class FixedGuidanceConfig(PluginConfig):
    heading_deg: float = Field(30.0, description="desired heading in the absolute frame (deg)")
    until_s: float | None = Field(None, ge=0, description="no guidance from this frame timestamp on (s); None = always")


class FixedGuidance(Scene):
    """Guidance toward a fixed heading (absolute frame), optionally ending at ``until_s``."""

    name = "fixed-guidance"
    Config = FixedGuidanceConfig
    provides = ("guidance",)

    def process(self, state):
        if self.config.until_s is not None and state.timestamp >= self.config.until_s:
            return None
        return {"guidance": Guidance(heading=math.radians(self.config.heading_deg), source="test")}




class CaneRecorder(Output):
    """Remembers the ``cane`` status each state carried (fed back by the rolling-tip output)."""

    name = "cane-recorder"
    Config = PluginConfig
    uses = ("cane",)
    seen: list = []

    def open(self):
        CaneRecorder.seen = []

    def emit(self, state):
        CaneRecorder.seen.append((state.frame.index, state.cane))


@hookimpl
def navaid_register_plugins(register):
    for cls in (PacedFrames, FixedGuidance, CaneRecorder):
        register(cls)


def build_pipeline(
    port: str, frames: int, heading_deg: float = 30.0, until_s: float | None = None, out_dir=None, extra_outputs=(), **tip
):
    """paced-frames → fixed-guidance → rolling-tip (the real plugin on ``port``) → cane-recorder
    (→ ``extra_outputs``: output classes with their config objects, built with the same context)."""
    from navaid.pipeline import Pipeline
    from navaid.plugin import RunContext
    from navaid_plugins.rolling_tip import RollingTipOutput

    def ctx():
        return RunContext(out_dir=out_dir, mode="realtime")

    return Pipeline(
        sensor=PacedFrames(PacedFrames.Config(frames=frames), ctx()),
        scene=[FixedGuidance(FixedGuidance.Config(heading_deg=heading_deg, until_s=until_s), ctx())],
        outputs=[
            RollingTipOutput(RollingTipOutput.Config(port=port, **tip), ctx()),
            CaneRecorder(None, ctx()),
            *(cls(config, ctx()) for cls, config in extra_outputs),
        ],
    )
