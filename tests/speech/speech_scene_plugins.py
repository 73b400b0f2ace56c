"""An in-test scene for the speech tests: a stairway approached from 5 m, an obstacle appearing."""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from navaid import Obstacle, PluginConfig, Scene, SceneObject, hookimpl


class ApproachConfig(PluginConfig):
    speed: float = Field(1.0, gt=0, description="walking speed toward the stairway (m/s)")
    obstacle_at_s: float = Field(1.0, ge=0, description="an obstacle appears 1 m ahead-left at this time (s)")


class ApproachScene(Scene):
    """A stairway straight ahead at 5 m − speed·t; from ``obstacle_at_s`` a box 1 m ahead-left."""

    name = "approach-scene"
    Config = ApproachConfig
    provides = ("objects", "obstacles")

    def process(self, state):
        t = state.timestamp
        distance = max(0.5, 5.0 - self.config.speed * t)
        objects = [SceneObject("stairway", 0.9, np.array([0.0, 0.5, distance]), np.array([1.2, 1.0, 0.6]), distance, 0.0)]
        obstacles = []
        if t >= self.config.obstacle_at_s:
            obstacles.append(Obstacle(np.array([-0.5, 0.5, 0.9]), np.zeros((4, 2)), 0.7, 1.0, math.radians(30)))
        return {"objects": objects, "obstacles": obstacles}


@hookimpl
def navaid_register_plugins(register):
    register(ApproachScene)
