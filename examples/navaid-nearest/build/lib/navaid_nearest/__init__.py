"""Example third-party navaid plugin: how far is the nearest surface straight ahead?

A scene plugin that looks at a central window of the depth image and provides the custom state
field ``nearest.distance_m`` (custom fields contain a dot), plus ``nearest.warning`` when it is
closer than a threshold. It shows every part of the plugin contract: a kebab-case ``name``, a
documented ``Config``, ``needs``/``provides``, ``process`` returning the provided fields, and the
``navaid_register_plugins`` hook.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from navaid import PluginConfig, Scene, hookimpl


class NearestAheadConfig(PluginConfig):
    window: float = Field(0.2, gt=0, le=1, description="width and height of the central window, as a fraction of the image (0-1]")
    warn_below_m: float = Field(1.0, gt=0, description="distance below which nearest.warning is true (m, > 0)")


class NearestAhead(Scene):
    """Distance to the nearest valid depth pixel in the centre of the image (m)."""

    name = "nearest-ahead"
    Config = NearestAheadConfig
    needs = ("depth",)
    provides = ("nearest.distance_m", "nearest.warning")

    def process(self, state):
        depth = state.frame.depth
        h, w = depth.shape
        dh, dw = max(1, int(h * self.config.window / 2)), max(1, int(w * self.config.window / 2))
        valid = depth[h // 2 - dh : h // 2 + dh, w // 2 - dw : w // 2 + dw]
        valid = valid[valid > 0]
        if valid.size == 0:
            return {"nearest.distance_m": None, "nearest.warning": False}
        nearest = float(np.percentile(valid, 2))  # robust to single-pixel noise
        return {"nearest.distance_m": nearest, "nearest.warning": nearest < self.config.warn_below_m}


@hookimpl
def navaid_register_plugins(register):
    register(NearestAhead)
